// The `seamtrack sweep` subcommand's options and run (service/eval/sweep.hpp),
// so tools/sweep_command.cpp registers it in one line.
#pragma once

#include <functional>

#include <CLI/CLI.hpp>

namespace seamtrack::eval {

// Adds "sweep" to app; after parsing, run() executes it and returns the exit
// status (0 ok, 1 a --ci check failed). Errors are thrown as in the other commands.
CLI::App* add_sweep_subcommand(CLI::App& app, std::function<int()>& run);

}  // namespace seamtrack::eval
