# vision/: the pure engine (no threads of its own, sockets, files or clocks).
# Public headers in vision/, the stages behind them in vision/internal/.
file(GLOB VISION_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/internal/*.cpp)
add_library(seamtrack_vision STATIC ${VISION_SOURCES})
target_include_directories(seamtrack_vision PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(seamtrack_vision PUBLIC opencv_core opencv_imgproc Eigen3::Eigen)
