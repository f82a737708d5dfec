# The OpenCV Hough peer the engine is measured against (seam_bench, a unit test).
add_library(seamtrack_hough_baseline STATIC hough_baseline.cpp)
target_include_directories(seamtrack_hough_baseline PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(seamtrack_hough_baseline PUBLIC seamtrack_vision opencv_core opencv_imgproc Eigen3::Eigen)

file(GLOB BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/seam_*.cpp)
if(BENCH_SOURCES)
  add_executable(seam_bench ${BENCH_SOURCES})
  target_include_directories(seam_bench PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(seam_bench PRIVATE seamtrack_vision seamtrack_sim seamtrack_hough_baseline seamtrack_eval seamtrack_daemon opencv_calib3d benchmark::benchmark)
endif()
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/modbus/CMakeLists.txt)
  add_subdirectory(modbus)
endif()
