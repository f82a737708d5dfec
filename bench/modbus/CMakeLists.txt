add_executable(modbus_bench modbus_bench.cpp)
target_link_libraries(modbus_bench PRIVATE seamtrack_protocol benchmark::benchmark Threads::Threads)
