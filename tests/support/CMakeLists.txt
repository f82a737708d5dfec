# tests/support/: what more than one test binary needs (header-only): the one
# Modbus client (mock PLC), the one bounded wait_until, the GVCP port lock, the
# one-line refusal check (one_line_refusal.hpp), a command line run to completion
# (run_command.hpp), the vision tests' cameras and scenes (vision_scenes.hpp), a sweep
# sequence's scene from its synth options (sweep_scenes.hpp), the
# one temp folder, 127.0.0.1 addresses (loopback.hpp).
add_library(seamtrack_test_support INTERFACE)
target_include_directories(seamtrack_test_support INTERFACE ${PROJECT_SOURCE_DIR})
target_link_libraries(seamtrack_test_support INTERFACE seamtrack_protocol Threads::Threads)
# The tests' own code is compiled without optimisation, in every preset: the
# product's code they drive keeps its preset's flags (-O3 in release, what the
# sanitizers check at -O1 in asan/tsan), while gtest's macro-generated test
# bodies compile about 3.5x faster at -O0 (seamtrackd_e2e_test.cpp under ASan:
# 53 s at -O1 -g1, 14 s at -O0 -g1). No test times its own code (speed is
# measured in bench/). The -O0 comes after the preset's flags, so it wins.
target_compile_options(seamtrack_test_support INTERFACE -O0)
