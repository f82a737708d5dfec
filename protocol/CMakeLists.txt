pkg_check_modules(MODBUS REQUIRED IMPORTED_TARGET libmodbus)

add_library(seamtrack_protocol STATIC
  register_map.cpp
  request_handler.cpp
  connection_policy.cpp
  server.cpp)
target_include_directories(seamtrack_protocol PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(seamtrack_protocol PUBLIC seamtrack_clock PkgConfig::MODBUS Threads::Threads)
