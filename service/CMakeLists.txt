# service/: wiring of sources, engine and publishers; the command-line tools.
file(GLOB EVAL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/eval/*.cpp)
add_library(seamtrack_eval STATIC ${EVAL_SOURCES})
target_include_directories(seamtrack_eval PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(seamtrack_eval PUBLIC seamtrack_vision opencv_imgcodecs nlohmann_json::nlohmann_json)

add_executable(seamtrack seamtrack_main.cpp)
target_link_libraries(seamtrack PRIVATE seamtrack_eval CLI11::CLI11)
