// seamtrack sweep: accuracy over generated sequences. Its options and run live
// beside the sweep itself (service/eval/sweep_cli.cpp).
#include <functional>
#include <utility>

#include "service/eval/sweep_cli.hpp"
#include "tools/command.hpp"

namespace seamtrack::tools {

Command add_sweep_command(CLI::App& app) {
    std::function<int()> run;
    CLI::App* sw = eval::add_sweep_subcommand(app, run);
    return {sw, "seamtrack sweep", std::move(run)};
}

}  // namespace seamtrack::tools
