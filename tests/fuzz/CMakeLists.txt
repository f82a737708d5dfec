# Fuzzing of every reader of untrusted input (docs/fuzzing.md). The targets are
# listed once, in fuzz_targets.def; target NAME is NAME.cpp here, its seeds
# corpus/NAME/, its optional dictionary dict/NAME.dict.
#
#  - Every build (gcc release/asan/tsan, clang): fuzz_replay_tests (label unit)
#    compiles each NAME.cpp with its entry function renamed to NAME_one and
#    replays the committed corpus plus a bounded deterministic random test.
#  - -DSEAMTRACK_FUZZ=ON (clang only): one libFuzzer binary per target, bin/NAME,
#    linked against copies of the readers built with coverage instrumentation
#    and ASan+UBSan; `cmake --build B --target fuzz_targets` builds only those
#    (scripts/fuzz.sh does this and runs them); CTest entries fuzz.NAME (label
#    fuzz) run each for SEAMTRACK_FUZZ_CTEST_RUNS inputs.

option(SEAMTRACK_FUZZ "Build the libFuzzer targets (clang only), see docs/fuzzing.md" OFF)

file(STRINGS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_targets.def _fuzz_lines REGEX "^SEAMTRACK_FUZZ_TARGET\\(")
set(_fuzz_names)
foreach(_line IN LISTS _fuzz_lines)
  if(NOT _line MATCHES "^SEAMTRACK_FUZZ_TARGET\\(([a-z0-9_]+), *([0-9]+)\\)")
    message(FATAL_ERROR "fuzz_targets.def: cannot read '${_line}'")
  endif()
  list(APPEND _fuzz_names ${CMAKE_MATCH_1})
  set(_fuzz_max_len_${CMAKE_MATCH_1} ${CMAKE_MATCH_2})
endforeach()

# Which reader each target drives: config (service/config), dataset (dataset/
# reader), protocol (protocol/ framing + request handler).
function(_fuzz_area name out)
  if(name MATCHES "^fuzz_config_")
    set(${out} config PARENT_SCOPE)
  elseif(name MATCHES "^fuzz_(dataset|truth)_")
    set(${out} dataset PARENT_SCOPE)
  elseif(name MATCHES "^fuzz_(request_handler|modbus_)")
    set(${out} protocol PARENT_SCOPE)
  else()
    message(FATAL_ERROR "tests/fuzz: no reader library known for ${name}")
  endif()
endfunction()

# --- every build but tsan: the replay test ------------------------------------
# Not in the TSan build: the readers it drives run on the test's one thread
# (tests/CMakeLists.txt, the single-thread rule; the guard checks these files).
if(SEAMTRACK_SANITIZE STREQUAL "thread")
  set(_replay_skip TRUE)
else()
  set(_replay_skip FALSE)
  file(GLOB _replay_guard_files RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} CONFIGURE_DEPENDS
       ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/*.hpp)
  seamtrack_single_thread_guard(${CMAKE_CURRENT_SOURCE_DIR} ${_replay_guard_files})
endif()
set(_replay_lib_config seamtrack_config)
set(_replay_lib_dataset seamtrack_dataset)
set(_replay_lib_protocol seamtrack_protocol)
set(_replay_objects)
set(_replay_libs)
set(_replay_names)
foreach(_name IN LISTS _fuzz_names)
  if(_replay_skip)
    break()
  endif()
  _fuzz_area(${_name} _area)
  if(NOT TARGET ${_replay_lib_${_area}})
    message(STATUS "tests/fuzz: ${_name} left out (no ${_replay_lib_${_area}} target)")
    continue()
  endif()
  add_library(fuzz_replay_${_name} OBJECT ${_name}.cpp)
  target_compile_definitions(fuzz_replay_${_name} PRIVATE LLVMFuzzerTestOneInput=${_name}_one)
  target_include_directories(fuzz_replay_${_name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(fuzz_replay_${_name} PRIVATE ${_replay_lib_${_area}})
  list(APPEND _replay_objects $<TARGET_OBJECTS:fuzz_replay_${_name}>)
  list(APPEND _replay_libs ${_replay_lib_${_area}})
  list(APPEND _replay_names ${_name})
endforeach()
list(REMOVE_DUPLICATES _replay_libs)
# The targets the replay test drives (fuzz_targets.def minus any left out above).
set(_replay_def "")
foreach(_name IN LISTS _replay_names)
  string(APPEND _replay_def "SEAMTRACK_FUZZ_TARGET(${_name}, ${_fuzz_max_len_${_name}})\n")
endforeach()
file(CONFIGURE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/fuzz_replay_targets.inc CONTENT "${_replay_def}" @ONLY)
if(_replay_names)
  add_executable(fuzz_replay_tests fuzz_replay_test.cpp ${_replay_objects})
  target_include_directories(fuzz_replay_tests PRIVATE ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR})
  target_link_libraries(fuzz_replay_tests PRIVATE ${_replay_libs} GTest::gtest_main)
  target_compile_definitions(fuzz_replay_tests PRIVATE SEAMTRACK_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  gtest_discover_tests(fuzz_replay_tests PROPERTIES LABELS unit TIMEOUT 300 DISCOVERY_TIMEOUT 60)
endif()

# --- -DSEAMTRACK_FUZZ=ON: the libFuzzer binaries ---------------------------------
if(NOT SEAMTRACK_FUZZ)
  return()
endif()
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "SEAMTRACK_FUZZ=ON needs clang (libFuzzer is part of it): "
                      "CC=clang CXX=clang++ cmake -S . -B build-fuzz -G Ninja -DSEAMTRACK_FUZZ=ON (scripts/fuzz.sh)")
endif()
set(SEAMTRACK_FUZZ_SANITIZERS "address,undefined" CACHE STRING "Sanitizers of the libFuzzer binaries and the readers they drive")
set(SEAMTRACK_FUZZ_CTEST_RUNS 20000 CACHE STRING "Inputs per target for the fuzz.* CTest entries")

# Any UBSan report is fatal (also without UBSAN_OPTIONS=halt_on_error=1);
# libstdc++ assertions catch out-of-range operator[] and friends.
set(_fuzz_common -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g -D_GLIBCXX_ASSERTIONS)
set(_fuzz_lib_flags -fsanitize=fuzzer-no-link,${SEAMTRACK_FUZZ_SANITIZERS} ${_fuzz_common})
set(_fuzz_exe_flags -fsanitize=fuzzer,${SEAMTRACK_FUZZ_SANITIZERS} ${_fuzz_common})

function(_fuzz_library name)
  cmake_parse_arguments(A "" "" "SOURCES;LIBS" ${ARGN})
  add_library(${name} STATIC ${A_SOURCES})
  target_include_directories(${name} PUBLIC ${PROJECT_SOURCE_DIR})
  target_compile_options(${name} PRIVATE ${_fuzz_lib_flags})
  target_link_libraries(${name} PUBLIC ${A_LIBS})
endfunction()

# The readers under test, compiled once more with instrumentation (only the
# sources the targets reach: no engine, no daemon).
find_package(yaml-cpp REQUIRED)
pkg_check_modules(SEAMTRACK_FUZZ_MODBUS REQUIRED IMPORTED_TARGET libmodbus)
file(GLOB _fuzz_config_sources CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/service/config/*.cpp)
_fuzz_library(seamtrack_fuzz_vision SOURCES ${PROJECT_SOURCE_DIR}/vision/camera_geometry.cpp)
_fuzz_library(seamtrack_fuzz_config SOURCES ${_fuzz_config_sources}
  LIBS seamtrack_fuzz_vision yaml-cpp CLI11::CLI11 opencv_core)
_fuzz_library(seamtrack_fuzz_dataset SOURCES ${PROJECT_SOURCE_DIR}/dataset/dataset.cpp
  LIBS seamtrack_fuzz_vision nlohmann_json::nlohmann_json opencv_core opencv_imgcodecs)
_fuzz_library(seamtrack_fuzz_protocol SOURCES
  ${PROJECT_SOURCE_DIR}/protocol/register_map.cpp
  ${PROJECT_SOURCE_DIR}/protocol/request_handler.cpp
  ${PROJECT_SOURCE_DIR}/protocol/connection_policy.cpp
  LIBS seamtrack_clock PkgConfig::SEAMTRACK_FUZZ_MODBUS)

set(_fuzz_work ${CMAKE_CURRENT_BINARY_DIR}/work)
foreach(_name IN LISTS _fuzz_names)
  _fuzz_area(${_name} _area)
  add_executable(${_name} ${_name}.cpp)
  target_compile_options(${_name} PRIVATE ${_fuzz_exe_flags})
  target_link_options(${_name} PRIVATE -fsanitize=fuzzer,${SEAMTRACK_FUZZ_SANITIZERS})
  target_link_libraries(${_name} PRIVATE seamtrack_fuzz_${_area})
  list(APPEND _fuzz_binaries ${_name})

  # CTest: a short run; new inputs go to the build tree, the committed corpus is
  # only read (second directory), crashes to work/NAME-artifacts/.
  file(MAKE_DIRECTORY ${_fuzz_work}/${_name} ${_fuzz_work}/${_name}-artifacts)
  set(_dict_arg)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/dict/${_name}.dict)
    set(_dict_arg -dict=${CMAKE_CURRENT_SOURCE_DIR}/dict/${_name}.dict)
  endif()
  add_test(NAME fuzz.${_name}
    COMMAND ${_name} -runs=${SEAMTRACK_FUZZ_CTEST_RUNS} -max_len=${_fuzz_max_len_${_name}} -timeout=10
            -rss_limit_mb=2048 -max_total_time=300 ${_dict_arg}
            -artifact_prefix=${_fuzz_work}/${_name}-artifacts/
            ${_fuzz_work}/${_name} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${_name})
  set_tests_properties(fuzz.${_name} PROPERTIES LABELS fuzz TIMEOUT 400 ENVIRONMENT
    "ASAN_OPTIONS=detect_leaks=1:quarantine_size_mb=16:malloc_context_size=10;UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1")
endforeach()
add_custom_target(fuzz_targets DEPENDS ${_fuzz_binaries})
