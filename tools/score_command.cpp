// seamtrack score DATASET PREDICTIONS [--tol PX] [--conf C]: the scorer alone
// (same output as score.py).
#include <iostream>
#include <memory>
#include <string>

#include "dataset/dataset.hpp"
#include "service/eval/scorer.hpp"
#include "tools/command.hpp"

namespace seamtrack::tools {

namespace {

struct ScoreArgs {
    std::string dataset, predictions;
    double tol = 0, conf = 0.5;
};

// Unlike eval, scores every truth frame, exactly as score.py does.
int run_score(const ScoreArgs& a) {
    const eval::DatasetMeta meta = eval::load_meta(a.dataset);
    const eval::SeamTable truth = eval::load_truth(a.dataset, meta);
    const eval::SeamTable pred = eval::read_table(a.predictions);
    eval::ScoreOptions so;
    if (a.tol > 0) so.tol_px = a.tol;
    so.conf = a.conf;
    const auto s = eval::score(truth, pred, meta.width, meta.mm_per_px_at_ref, so);
    std::cout << eval::to_json(s).dump() << std::endl;
    return 0;
}

}  // namespace

Command add_score_command(CLI::App& app) {
    auto a = std::make_shared<ScoreArgs>();
    auto* sc = app.add_subcommand("score", "Score a prediction CSV against DATASET/truth.csv (same output as score.py)");
    sc->add_option("DATASET", a->dataset, "dataset folder")->required();
    sc->add_option("PREDICTIONS", a->predictions, "prediction CSV")->required();
    sc->add_option("--tol", a->tol, "px (default 2 px per 768 px of width)")->check(CLI::PositiveNumber);
    sc->add_option("--conf", a->conf, "confidence at which a result counts as asserted");
    return {sc, "seamtrack score", [a] { return run_score(*a); }};
}

}  // namespace seamtrack::tools
