# Soak test (label `soak`): seamtrackd on a separate simulated camera process at
# full rate for SEAMTRACK_SOAK_SECONDS (default 180), with 16 mock PLCs at 100 Hz,
# HTTP scrapes every second and the camera killed and restarted every ~25 s.
# Runs with a plain `ctest`; alone: `ctest -L soak`.
set(SEAMTRACK_SOAK_DEFAULT_SECONDS 180)
add_executable(soak_tests soak_test.cpp)
target_link_libraries(soak_tests PRIVATE seamtrack_protocol seamtrack_test_support GTest::gtest_main nlohmann_json::nlohmann_json
  Threads::Threads)
target_compile_definitions(soak_tests PRIVATE
  SEAMTRACK_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  SEAMTRACK_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}"
  SEAMTRACK_SOAK_DEFAULT_SECONDS=${SEAMTRACK_SOAK_DEFAULT_SECONDS})
# One CTest entry for the whole binary (one TEST). It runs the service and the camera
# as child processes on 127.0.0.1 and uses the GVCP port 3956 like the integration
# tests: same resource lock. TIMEOUT = the default duration + setup, shutdown and margin;
# a long manual run (SEAMTRACK_SOAK_SECONDS=28800) runs the binary directly or
# passes ctest --timeout.
add_test(NAME soak.SeamtrackdSoak COMMAND soak_tests)
set_tests_properties(soak.SeamtrackdSoak PROPERTIES
  LABELS soak
  RESOURCE_LOCK loopback_gige
  TIMEOUT 420)
