# The sanitizer presets build the product in unity mode (CMAKE_UNITY_BUILD:
# fewer, larger translation units, about half the compile time), but not the
# tests: test files keep file-local helpers with common names (kConfig, slurp,
# FakeSource) that would clash in one translation unit.
set(CMAKE_UNITY_BUILD OFF)

# Header-only helpers more than one test binary uses (tests/support/).
add_subdirectory(support)

# One GoogleTest binary per label (unit: two, see below); each TEST becomes its
# own CTest entry. Sources: every LABEL/*_test.cpp, less those listed after
# EXCLUDE, or only those listed after ONLY; the rest of ARGN: libraries.
function(seamtrack_test_binary name label)
  cmake_parse_arguments(PARSE_ARGV 2 arg "" "" "EXCLUDE;ONLY")
  if(arg_ONLY)
    list(TRANSFORM arg_ONLY PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/${label}/ OUTPUT_VARIABLE srcs)
  else()
    file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${label}/*_test.cpp)
    foreach(f IN LISTS arg_EXCLUDE)
      list(REMOVE_ITEM srcs ${CMAKE_CURRENT_SOURCE_DIR}/${label}/${f})
    endforeach()
  endif()
  if(NOT srcs)
    return()
  endif()
  add_executable(${name} ${srcs})
  target_link_libraries(${name} PRIVATE seamtrack_eval seamtrack_dataset seamtrack_sim seamtrack_vision seamtrack_test_support GTest::gtest_main GTest::gmock ${arg_UNPARSED_ARGUMENTS})
  target_compile_definitions(${name} PRIVATE
    SEAMTRACK_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    SEAMTRACK_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
  if(label STREQUAL "integration")
    # Integration tests share fixed loopback resources (a GigE camera's GVCP port
    # 3956 on 127.0.0.1, real or simulated): one at a time, even under ctest -j.
    gtest_discover_tests(${name} PROPERTIES LABELS ${label} RESOURCE_LOCK loopback_gige DISCOVERY_TIMEOUT 60)
  else()
    gtest_discover_tests(${name} PROPERTIES LABELS ${label} DISCOVERY_TIMEOUT 60)
  endif()
endfunction()

# The unit test files in which no code runs on a second thread: neither the test
# nor anything it calls starts one (no std::thread/jthread/async, no ThreadScope,
# no component that owns a thread: pipeline, recorders, HTTP/Modbus servers,
# camera sources, the evaluator's and sweep's worker pools; OpenCV's own
# parallel_for_ workers do not count, they run no seamtrack code and TSan cannot
# see inside them). They build as unit_single_thread_tests (label unit, run in
# the release and ASan+UBSan stages like every unit test) and are left out of the
# TSan build: ThreadSanitizer reports races between threads, and with one thread
# there is nothing for it to find (docs/contributing.md, "CI stages").
# The rule for a new file: list it here only if nothing it runs starts a thread;
# when in doubt, leave it out (it then runs under TSan too, which is always safe).
# A guard below refuses a listed file that uses a thread primitive or includes a
# project header whose header or .cpp does.
set(SEAMTRACK_SINGLE_THREAD_UNIT_TESTS
  calibration_test.cpp
  config_deploy_test.cpp
  config_jobs_test.cpp
  config_keys_test.cpp
  config_test.cpp
  dataset_test.cpp
  frame_undistorter_test.cpp
  hough_baseline_test.cpp
  mirrored_setup_test.cpp
  plate_quantities_test.cpp
  plate_truth_dataset_test.cpp
  scene_generator_test.cpp
  scorer_test.cpp
  sources_logic_test.cpp
  spacing_check_test.cpp
  supervisor_policy_test.cpp
  vision_detector_test.cpp
  vision_geometry_test.cpp
  vision_stages_test.cpp
  vision_tracker_test.cpp)
include(${CMAKE_CURRENT_SOURCE_DIR}/single_thread_guard.cmake)
seamtrack_single_thread_guard(${CMAKE_CURRENT_SOURCE_DIR}/unit ${SEAMTRACK_SINGLE_THREAD_UNIT_TESTS})

seamtrack_test_binary(unit_tests unit seamtrack_daemon seamtrack_calibration
  EXCLUDE ${SEAMTRACK_SINGLE_THREAD_UNIT_TESTS})
if(NOT SEAMTRACK_SANITIZE STREQUAL "thread")
  seamtrack_test_binary(unit_single_thread_tests unit seamtrack_daemon seamtrack_calibration seamtrack_hough_baseline
    ONLY ${SEAMTRACK_SINGLE_THREAD_UNIT_TESTS})
endif()
seamtrack_test_binary(accuracy_tests accuracy seamtrack_daemon seamtrack_calibration)
seamtrack_test_binary(integration_tests integration seamtrack_daemon)

# seamtrackd's own main with a test-only main-loop hook that makes the engine hang
# on schedule (SEAMTRACK_TEST_ENGINE_STALL=AFTER_MS:FOR_MS), for the watchdog test.
# The shipped seamtrackd links service/seamtrackd_no_loop_hook.cpp instead.
add_executable(seamtrackd_stall_test_bin
  ${PROJECT_SOURCE_DIR}/service/seamtrackd_main.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/integration/stall_injection/engine_stall_hook.cpp)
target_link_libraries(seamtrackd_stall_test_bin PRIVATE seamtrack_daemon)
target_compile_definitions(seamtrackd_stall_test_bin PRIVATE SEAMTRACK_VERSION="${PROJECT_VERSION}")
# unit/calibrate_cli_test.cpp runs the seamtrack tool; so do the integration tests
# (seamtrack simcam as a camera process, seamtrack calibrate --grab).
if(TARGET unit_tests)
  add_dependencies(unit_tests seamtrack)
endif()
if(TARGET integration_tests)
  add_dependencies(integration_tests seamtrackd_stall_test_bin seamtrackd seamtrack)
endif()

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/protocol/CMakeLists.txt)
  add_subdirectory(protocol)
endif()

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/soak/CMakeLists.txt)
  add_subdirectory(soak)
endif()

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/CMakeLists.txt)
  add_subdirectory(fuzz)
endif()

# The accuracy sweep's CI subset (docs/accuracy.md, service/eval/sweep.cpp): generated
# sequences across every condition bucket, and 40 plates with no line pair, one core,
# about 2 minutes; fails with one line per missed regression floor (accuracy and
# confident_wrong of both modes at today's figures less a margin, no engine exception,
# tracking no worse than detection in any bucket, nothing valid without a line pair) and lists the issue's targets that are not met yet (docs/accuracy.md).
add_test(NAME accuracy.sweep_ci COMMAND $<TARGET_FILE:seamtrack> sweep --ci --quiet)
set_tests_properties(accuracy.sweep_ci PROPERTIES LABELS accuracy TIMEOUT 1200)

# The Debian package (packaging/debian.cmake, scripts/package.sh): cpack from this
# build tree, its control data and file list, lintian with 0 errors, the unit against
# the package, and the packaged seamtrackd's --print-config run from an unpacked root
# (tests/package/deb_package_test.sh; about 15 s). The package is the release build's:
# not registered in the sanitizer builds (scripts/sanitize.sh runs the integration label).
if(NOT SEAMTRACK_SANITIZE)
  add_test(NAME integration.deb_package
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/package/deb_package_test.sh
            ${CMAKE_CPACK_COMMAND} ${CMAKE_BINARY_DIR} ${PROJECT_SOURCE_DIR} ${PROJECT_VERSION})
  set_tests_properties(integration.deb_package PROPERTIES LABELS integration TIMEOUT 300)
  # The maintainer scripts under the real dpkg, adduser and deb-systemd-helper:
  # install, upgrade, invalid configuration, remove, purge, in a private mount
  # namespace over overlays of /usr /etc /var (the host is never touched; about 25 s).
  # Skipped (77) where unshare -m is not allowed (root with CAP_SYS_ADMIN).
  add_test(NAME integration.deb_install
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/package/deb_install_test.sh
            ${CMAKE_CPACK_COMMAND} ${CMAKE_BINARY_DIR} ${PROJECT_VERSION})
  set_tests_properties(integration.deb_install PROPERTIES LABELS integration TIMEOUT 300 SKIP_RETURN_CODE 77)
endif()
