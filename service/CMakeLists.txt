# service/: wiring of sources, engine and publishers; the evaluation tools' library.
file(GLOB EVAL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/eval/*.cpp)
add_library(seamtrack_eval STATIC ${EVAL_SOURCES})
target_include_directories(seamtrack_eval PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(seamtrack_eval PUBLIC seamtrack_vision seamtrack_sim seamtrack_dataset opencv_imgcodecs nlohmann_json::nlohmann_json CLI11::CLI11)

# --- seamtrackd: one static library per room, so a change recompiles one room.
pkg_check_modules(ARAVIS REQUIRED IMPORTED_TARGET aravis-0.8)
find_package(Boost 1.81 REQUIRED CONFIG)
find_package(prometheus-cpp CONFIG REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(spdlog REQUIRED)

function(seamtrack_room name dir)
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/*.cpp)
  add_library(${name} STATIC ${srcs})
  target_include_directories(${name} PUBLIC ${PROJECT_SOURCE_DIR})
  target_link_libraries(${name} PUBLIC ${ARGN})
endfunction()

# Frame sources: Aravis GigE camera, the simulated GigE camera, files.
seamtrack_room(seamtrack_sources sources
  seamtrack_vision seamtrack_sim seamtrack_dataset PkgConfig::ARAVIS opencv_videoio opencv_imgcodecs spdlog::spdlog Threads::Threads)
# HTTP (Beast + Asio compile slowly: they stay in this room only). It shares the
# Modbus server's connection-eviction policy (protocol/connection_policy).
seamtrack_room(seamtrack_http http seamtrack_protocol Boost::headers Threads::Threads)
# Configuration: YAML file + command line.
seamtrack_room(seamtrack_config config seamtrack_vision seamtrack_sim yaml-cpp CLI11::CLI11)
# Camera calibration (seamtrack calibrate): OpenCV calib3d, the config writer.
seamtrack_room(seamtrack_calibration calibration
  seamtrack_config seamtrack_vision opencv_calib3d opencv_imgproc opencv_imgcodecs nlohmann_json::nlohmann_json)
# The daemon's pipeline: engine thread, publishers, metrics, snapshot, status.
seamtrack_room(seamtrack_daemon daemon
  seamtrack_sources seamtrack_http seamtrack_config seamtrack_protocol seamtrack_vision seamtrack_dataset
  prometheus-cpp::core nlohmann_json::nlohmann_json spdlog::spdlog opencv_imgproc opencv_imgcodecs opencv_calib3d)

# The shipped binary has no main-loop hook (seamtrackd_loop_hook.hpp); the tests'
# seamtrackd_stall_test_bin (tests/CMakeLists.txt) is the same main with one.
add_executable(seamtrackd seamtrackd_main.cpp seamtrackd_no_loop_hook.cpp)
target_link_libraries(seamtrackd PRIVATE seamtrack_daemon)
target_compile_definitions(seamtrackd PRIVATE SEAMTRACK_VERSION="${PROJECT_VERSION}")
