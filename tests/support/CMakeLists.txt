# tests/support/: what more than one test binary needs (header-only): the one
# Modbus client (mock PLC), the one bounded wait_until, the GVCP port lock, the
# vision tests' cameras and scenes (vision_scenes.hpp), the one temp folder,
# 127.0.0.1 addresses (loopback.hpp).
add_library(seamtrack_test_support INTERFACE)
target_include_directories(seamtrack_test_support INTERFACE ${PROJECT_SOURCE_DIR})
target_link_libraries(seamtrack_test_support INTERFACE seamtrack_protocol Threads::Threads)
