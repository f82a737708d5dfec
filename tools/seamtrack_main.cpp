// seamtrack command-line tool.
//   seamtrack eval DATASET [--predictions FILE] [--mode detect|track] [--threads N] ...   (eval_command.cpp)
//   seamtrack score DATASET PREDICTIONS [--tol PX] [--conf C]                              (score_command.cpp)
//   seamtrack synth OUTDIR --frames N --seed S [scene options]                            (synth_command.cpp)
//   seamtrack sweep [--sequences N] [--frames F] [--seed S] [--ci] [--fit-confidence FILE] ...   (service/eval/sweep_cli.cpp)
//   seamtrack calibrate IMAGES... --board COLSxROWS --square-mm S [--write FILE] [--report DIR] ...  (calibrate_command.cpp)
//   seamtrack calibrate --grab N [--config FILE] [--camera SOURCE] [--grab-interval-ms MS] ...  views from the camera
//   seamtrack simcam [--config FILE] [--fps HZ] [--images DIR]   the simulated GigE camera alone, until SIGINT/SIGTERM
//                    [--fault KINDS --fault-start-ms N --fault-period-ms N --fault-duration-ms N
//                     --fault-windows N --fault-loss-ratio R --fault-size WxH]   fault injection (simcam_command.cpp)
// Exit status: 0 ok, 2 bad input (bad dataset, bad arguments), 1 other failure.
#include <exception>
#include <iostream>
#include <stdexcept>
#include <vector>

#include <CLI/CLI.hpp>
#include <opencv2/core/utils/logger.hpp>

#include "dataset/dataset.hpp"
#include "tools/command.hpp"

namespace {

using seamtrack::tools::Command;
using seamtrack::tools::kExitBadInput;
using seamtrack::tools::kExitFailure;

int run_reporting_errors(const Command& c) {
    try {
        return c.run();
    } catch (const seamtrack::eval::DatasetError& e) {
        std::cerr << c.label << ": error: " << e.what() << "\n";
        return kExitBadInput;
    } catch (const std::invalid_argument& e) {
        std::cerr << c.label << ": error: " << e.what() << "\n";
        return kExitBadInput;
    } catch (const std::exception& e) {
        std::cerr << c.label << ": failure: " << e.what() << "\n";
        return kExitFailure;
    } catch (...) {
        std::cerr << c.label << ": failure: unknown exception\n";
        return kExitFailure;
    }
}

}  // namespace

int main(int argc, char** argv) try {
    // Our errors name the file; OpenCV's own decoder warnings would add stray stderr lines.
    cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_SILENT);

    CLI::App app{"seamtrack: calibration/groove line detection for the plate-cutting robot"};
    app.require_subcommand(1);
    namespace tools = seamtrack::tools;
    const std::vector<Command> commands{tools::add_eval_command(app),  tools::add_synth_command(app),
                                        tools::add_score_command(app), tools::add_simcam_command(app),
                                        tools::add_sweep_command(app), tools::add_calibrate_command(app)};
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        const int rc = app.exit(e);  // prints help or the parse error
        return rc == 0 ? 0 : kExitBadInput;
    }
    for (const Command& c : commands)
        if (c.app->parsed()) return run_reporting_errors(c);
    return kExitBadInput;
} catch (const std::exception& e) {  // registering the subcommands (CLI11): a bug, reported like any failure
    std::cerr << "seamtrack: failure: " << e.what() << "\n";
    return kExitFailure;
}
