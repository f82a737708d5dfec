// seamtrack eval DATASET [--predictions FILE | --no-predictions] [--mode detect|track] [--threads N]
//                [--seed S] [--frames N] [--quiet]: the engine over a dataset, one JSON line of scores.
#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "dataset/dataset.hpp"
#include "dataset/recording.hpp"
#include "service/eval/evaluator.hpp"
#include "service/eval/replay.hpp"
#include "tools/command.hpp"

namespace seamtrack::tools {

namespace {

namespace fs = std::filesystem;

struct EvalArgs {
    std::string dataset;
    std::string predictions;
    bool no_predictions = false;
    std::string mode = "detect";
    int threads = 0;
    std::uint64_t seed = 1;
    int frames = 0;
    bool quiet = false;
};

// The default prediction file goes to the current directory: a name from
// meta.json must not be able to point anywhere else.
std::string safe_file_name(const std::string& name) {
    std::string out;
    for (char c : name) {
        const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '-' ||
                        c == '_' || (c == '.' && !out.empty());
        out += ok ? c : '_';
    }
    return out.empty() ? "dataset" : out;
}

// A recording of seamtrackd (results.csv beside meta.json): replayed through the engine the
// service ran and compared with what it published; exit 1 when not reproduced.
// Writes the predictions (unless --no-predictions) and prints the summary line with
// their path (null when not written); shared by evaluation and recording replay.
template <class Table>
void print_summary(const EvalArgs& a, const std::string& name, const Table& predictions, nlohmann::json j) {
    if (!a.no_predictions) {
        const fs::path out =
            a.predictions.empty() ? fs::path(safe_file_name(name) + ".predictions.csv") : fs::path(a.predictions);
        eval::write_table(out, predictions);
        j["predictions"] = out.string();
    } else {
        j["predictions"] = nullptr;
    }
    // replace: a folder name that is not UTF-8 must not make dump() throw.
    std::cout << j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) << std::endl;
}

int run_recording_replay(const EvalArgs& a) {
    eval::ReplayOptions opt;
    opt.threads = a.threads > 0 ? a.threads : 1;
    opt.progress = !a.quiet && ::isatty(STDERR_FILENO) == 1;
    const eval::ReplayResult r = eval::run_replay(a.dataset, opt);
    print_summary(a, r.meta.name, r.predictions, eval::replay_json(r));
    return r.reproduced() ? 0 : 1;
}

int run_eval(const EvalArgs& a) {
    if (eval::is_recording(a.dataset) && !fs::exists(fs::path(a.dataset) / "truth.csv")) return run_recording_replay(a);
    eval::EvalOptions opt;
    opt.mode = a.mode;
    opt.threads = a.threads;
    opt.seed = a.seed;
    if (a.frames > 0) opt.max_frames = a.frames;
    opt.progress = !a.quiet && ::isatty(STDERR_FILENO) == 1;

    const eval::EvalResult r = eval::run_eval(a.dataset, opt);
    print_summary(a, r.meta.name, r.predictions, eval::summary_json(r));
    return 0;
}

}  // namespace

Command add_eval_command(CLI::App& app) {
    auto a = std::make_shared<EvalArgs>();
    auto* ev = app.add_subcommand("eval", "Run the engine over a dataset (tests/data/datasets/FORMAT.md), write "
                                          "predictions, print one JSON line of scores (score.py semantics)");
    ev->add_option("DATASET", a->dataset,
                   "dataset folder (meta.json, truth.csv, frames/); a seamtrackd recording (results.csv, no "
                   "truth.csv) is replayed and compared with its results.csv (exit 1 when not reproduced)")
        ->required();
    ev->add_option("--predictions", a->predictions,
                   "prediction CSV to write (default: ./<dataset name>.predictions.csv)");
    ev->add_flag("--no-predictions", a->no_predictions, "score in memory only, write no prediction file");
    ev->add_option("--mode", a->mode, "detect (detection alone on every frame) | track (particle-filter tracking)")
        ->check(CLI::IsMember({"detect", "track"}));
    ev->add_option("--threads", a->threads, "cores the engine and OpenCV may use (0 = all)")
        ->check(CLI::Range(0, 1024));
    ev->add_option("--seed", a->seed, "detector seed (default 1)");
    ev->add_option("--frames", a->frames,
                   "evaluate only the first N frames; scores then cover those frames only")
        ->check(CLI::Range(1, 100000000));
    ev->add_flag("--quiet", a->quiet, "no progress counter or notes on stderr");
    return {ev, "seamtrack eval", [a] { return run_eval(*a); }};
}

}  // namespace seamtrack::tools
