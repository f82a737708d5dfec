# Protocol (Modbus TCP) tests: one binary per label, each TEST a CTest entry.
add_executable(protocol_unit_tests
  register_map_test.cpp
  request_handler_test.cpp
  connection_policy_test.cpp)
target_link_libraries(protocol_unit_tests PRIVATE seamtrack_protocol seamtrack_test_support GTest::gtest_main)
target_include_directories(protocol_unit_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
gtest_discover_tests(protocol_unit_tests PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)

add_executable(protocol_integration_tests
  server_test.cpp
  consistency_test.cpp
  external_clients_test.cpp
  malformed_input_test.cpp)
target_link_libraries(protocol_integration_tests PRIVATE seamtrack_protocol seamtrack_test_support GTest::gtest_main Threads::Threads)
target_include_directories(protocol_integration_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(protocol_integration_tests PRIVATE
  PROTOCOL_TEST_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
gtest_discover_tests(protocol_integration_tests PROPERTIES LABELS integration TIMEOUT 120
  DISCOVERY_TIMEOUT 60)
