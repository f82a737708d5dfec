# sim/: synthetic plate scenes with exact truth (the scene generator, the
# plate-frame truth), for the simulated camera, the tools, tests and benchmarks.
# Deterministic and pure like the engine (no threads, files or clocks).
file(GLOB SIM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(seamtrack_sim STATIC ${SIM_SOURCES})
target_include_directories(seamtrack_sim PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(seamtrack_sim PUBLIC seamtrack_vision opencv_core)
