// C++ port of score.py (tests/data/datasets/score.py) with identical semantics: same
// tolerance, per-line mean error, 80% coverage rule, asserted/confident_wrong
// and the same percentile definition, so both print the same numbers.
#pragma once

#include <array>
#include <optional>
#include <vector>

#include <nlohmann/json.hpp>

#include "dataset/dataset.hpp"

namespace seamtrack::eval {

struct ScoreOptions {
    std::optional<double> tol_px;  // default 2 * max(1, width / 768)
    double conf = 0.5;             // min confidence of both lines for "asserted"
};

struct Score {
    int frames = 0;
    double tol_px = 0;
    double acc_both = 0, acc_groove = 0, acc_calibration = 0;
    double asserted = 0, confident_wrong = 0;
    double groove_err_px_p50 = 0, groove_err_px_p95 = 0;
    double cal_err_px_p50 = 0, cal_err_px_p95 = 0;
    double groove_err_mm_p95 = 0;
    // Per scored frame (ascending frame order), per line: mean abs error, inf = missed.
    std::vector<std::array<double, 2>> err;
};

// score.py's pct(): sorted(v)[min(n-1, int(q*n))], inf for an empty list.
double percentile(std::vector<double> v, double q);

// Scores `pred` against the frames present in `truth`. Throws DatasetError
// when truth has no frames or lacks a line for one of its frames (score.py
// would crash there).
Score score(const SeamTable& truth, const SeamTable& pred, int width, double mm_per_px_at_ref,
            const ScoreOptions& opt = {});

// The keys score.py prints. Non-finite values become null (score.py prints
// Infinity/NaN, which is not valid JSON).
nlohmann::json to_json(const Score& s);

// A number for a JSON summary: null when not finite, as to_json() writes them.
nlohmann::json finite_or_null(double v);

}  // namespace seamtrack::eval
