pkg_check_modules(MODBUS REQUIRED IMPORTED_TARGET libmodbus)

add_library(seamtrack_protocol STATIC
  register_map.cpp
  request_handler.cpp
  connection_policy.cpp
  server.cpp)
target_include_directories(seamtrack_protocol PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(seamtrack_protocol PUBLIC PkgConfig::MODBUS Threads::Threads)

# Optional libFuzzer target over the request handling (clang only). The
# library sources are rebuilt with coverage instrumentation for it.
#   CC=clang CXX=clang++ cmake -S . -B build-fuzz -G Ninja -DSEAMTRACK_SANITIZE=address,undefined
#   cmake --build build-fuzz --target fuzz_request_handler
#   build-fuzz/bin/fuzz_request_handler -runs=200000 -max_len=1024
if(CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  add_library(seamtrack_protocol_fuzz STATIC EXCLUDE_FROM_ALL
    register_map.cpp request_handler.cpp connection_policy.cpp)
  target_include_directories(seamtrack_protocol_fuzz PUBLIC ${PROJECT_SOURCE_DIR})
  target_compile_options(seamtrack_protocol_fuzz PRIVATE -fsanitize=fuzzer-no-link)
  target_link_libraries(seamtrack_protocol_fuzz PUBLIC PkgConfig::MODBUS)
  add_executable(fuzz_request_handler EXCLUDE_FROM_ALL fuzz_request_handler.cpp)
  target_compile_options(fuzz_request_handler PRIVATE -fsanitize=fuzzer)
  target_link_options(fuzz_request_handler PRIVATE -fsanitize=fuzzer)
  target_link_libraries(fuzz_request_handler PRIVATE seamtrack_protocol_fuzz)
endif()
