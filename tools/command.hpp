// One `seamtrack` subcommand per file: add_<name>_command(app) registers the
// subcommand and its options on app and returns how to run it once app has
// parsed the command line (seamtrack_main.cpp).
#pragma once

#include <functional>

#include <CLI/CLI.hpp>

namespace seamtrack::tools {

// Exit status of every subcommand: 0 ok, 2 bad input, 1 other failure.
constexpr int kExitFailure = 1;
constexpr int kExitBadInput = 2;

struct Command {
    CLI::App* app = nullptr;   // the subcommand (app->parsed() after parsing)
    const char* label = "";    // names it in error lines: "seamtrack eval: error: ..."
    // The exit status. Bad input is thrown as eval::DatasetError or
    // std::invalid_argument, other failures as other exceptions (seamtrack_main.cpp
    // reports them); a command may also report an error itself and return its status.
    std::function<int()> run;
};

// In the order `seamtrack --help` lists them.
Command add_eval_command(CLI::App& app);    // eval_command.cpp
Command add_synth_command(CLI::App& app);   // synth_command.cpp
Command add_score_command(CLI::App& app);   // score_command.cpp
Command add_simcam_command(CLI::App& app);  // simcam_command.cpp
Command add_sweep_command(CLI::App& app);   // sweep_command.cpp (service/eval/sweep_cli)
Command add_calibrate_command(CLI::App& app);  // calibrate_command.cpp

}  // namespace seamtrack::tools
