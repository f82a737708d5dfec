# tools/: the `seamtrack` command-line tool, one file per subcommand
# (eval, score, synth, simcam, calibrate; sweep's options live in service/eval/sweep_cli,
# synth's option table in service/eval/synth_cli, which tests/support/sweep_scenes.hpp parses too).
file(GLOB TOOLS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(seamtrack ${TOOLS_SOURCES})
target_include_directories(seamtrack PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(seamtrack PRIVATE seamtrack_eval seamtrack_dataset seamtrack_daemon seamtrack_calibration CLI11::CLI11)
