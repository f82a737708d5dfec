// Known answers for the C++ port of score.py.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "service/eval/scorer.hpp"

using namespace seamtrack::eval;

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNan = std::numeric_limits<double>::quiet_NaN();

// 10 rows; calibration at x = 100 + r, groove at x = 300 + r (exactly representable).
SeamTable make_truth(int frames) {
    SeamTable t;
    std::vector<int> rows;
    for (int r = 0; r < 10; ++r) rows.push_back(r * 4);
    t.columns = row_columns(rows);
    for (int f = 0; f < frames; ++f)
        for (int line = 0; line < 2; ++line) {
            SeamEntry e;
            for (int r = 0; r < 10; ++r) e.x.push_back((line ? 300.0 : 100.0) + r);
            t.entries[{f, line}] = e;
        }
    return t;
}

SeamTable as_prediction(const SeamTable& truth, double conf) {
    SeamTable p = truth;
    p.has_confidence = true;
    for (auto& kv : p.entries) kv.second.confidence = conf;
    return p;
}

}  // namespace

TEST(Scorer, PerfectPredictionScoresOne) {
    const auto truth = make_truth(5);
    const Score s = score(truth, as_prediction(truth, 0.9), 640, 0.15);
    EXPECT_EQ(s.frames, 5);
    EXPECT_EQ(s.tol_px, 2.0);
    EXPECT_EQ(s.acc_both, 1.0);
    EXPECT_EQ(s.acc_groove, 1.0);
    EXPECT_EQ(s.acc_calibration, 1.0);
    EXPECT_EQ(s.asserted, 1.0);
    EXPECT_EQ(s.confident_wrong, 0.0);
    EXPECT_EQ(s.groove_err_px_p95, 0.0);
    EXPECT_EQ(s.groove_err_mm_p95, 0.0);
}

TEST(Scorer, ErrorExactlyAtToleranceIsCorrect) {
    const auto truth = make_truth(2);
    auto p = as_prediction(truth, 1.0);
    for (double& x : p.entries[{0, 1}].x) x += 2.0;                    // exactly tol
    for (double& x : p.entries[{1, 1}].x) x += 2.0 + 1e-9;  // just above (nextafter would round away at 300)
    const Score s = score(truth, p, 640, 0.5);
    EXPECT_EQ(s.err[0][1], 2.0);
    EXPECT_EQ(s.acc_groove, 0.5);
    EXPECT_EQ(s.acc_calibration, 1.0);
    EXPECT_EQ(s.confident_wrong, 0.5);
    EXPECT_EQ(s.groove_err_px_p95, s.err[1][1]);
    EXPECT_DOUBLE_EQ(s.groove_err_mm_p95, s.err[1][1] * 0.5);
    // Mean, not max: errors 0 and 4 on alternate rows average to 2 -> correct.
    auto q = as_prediction(truth, 1.0);
    for (std::size_t i = 0; i < 10; ++i) q.entries[{0, 0}].x[i] += (i % 2) ? 4.0 : 0.0;
    EXPECT_EQ(score(truth, q, 640, 1).err[0][0], 2.0);
}

TEST(Scorer, EightyPercentCoverageRule) {
    auto truth = make_truth(3);
    auto p = as_prediction(truth, 1.0);
    for (int i = 0; i < 2; ++i) p.entries[{0, 1}].x[i] = kNan;  // 8 of 10: scored
    for (int i = 0; i < 3; ++i) p.entries[{1, 1}].x[i] = kNan;  // 7 of 10: missed
    // Rows where the truth is outside [0, width) or NaN do not count: 8 visible, 7 estimated -> missed;
    truth.entries[{2, 1}].x[0] = -1.0;
    truth.entries[{2, 1}].x[1] = 640.0;
    p.entries[{2, 1}].x[2] = kNan;
    p.entries[{2, 1}].x[0] = 12345.0;  // ignored: truth not visible there
    const Score s = score(truth, p, 640, 1);
    EXPECT_EQ(s.err[0][1], 0.0);
    EXPECT_EQ(s.err[1][1], kInf);
    EXPECT_EQ(s.err[2][1], 0.0);  // 7 >= 0.8 * 8 = 6.4 -> scored
    truth.entries[{2, 1}].x[3] = kNan;  // 7 visible; p has 6 of them -> 6 >= 5.6 scored
    EXPECT_EQ(score(truth, p, 640, 1).err[2][1], 0.0);
    p.entries[{2, 1}].x[4] = kNan;  // 5 of 7 -> missed
    EXPECT_EQ(score(truth, p, 640, 1).err[2][1], kInf);
}

TEST(Scorer, NoVisibleTruthCountsAsMissed) {
    auto truth = make_truth(1);
    for (double& x : truth.entries[{0, 0}].x) x = kNan;
    const Score s = score(truth, as_prediction(truth, 1.0), 640, 1);
    EXPECT_EQ(s.err[0][0], kInf);  // score.py: d empty -> inf
    EXPECT_EQ(s.acc_calibration, 0.0);
}

TEST(Scorer, ConfidentWrongAndAsserted) {
    const auto truth = make_truth(4);
    auto p = as_prediction(truth, 0.9);
    for (double& x : p.entries[{0, 1}].x) x += 5.0;  // wrong, asserted
    for (double& x : p.entries[{1, 1}].x) x += 5.0;  // wrong, one line under 0.5
    p.entries[{1, 0}].confidence = 0.49;
    p.entries[{2, 0}].confidence = 0.5;              // right, exactly at threshold: asserted
    p.entries.erase({3, 1});                          // missing line: not detected, conf 0
    const Score s = score(truth, p, 640, 1);
    EXPECT_EQ(s.asserted, 0.5);         // frames 0, 2
    EXPECT_EQ(s.confident_wrong, 0.25);  // frame 0
    EXPECT_EQ(s.acc_groove, 0.25);
    EXPECT_EQ(s.acc_calibration, 1.0);
    EXPECT_EQ(s.acc_both, 0.25);
    EXPECT_EQ(s.err[3][1], kInf);
}

TEST(Scorer, NanConfidenceBehavesLikePythonMin) {
    // score.py: min(1.0, nan) == 1.0, so a NaN confidence does not lower conf_min.
    const auto truth = make_truth(1);
    auto p = as_prediction(truth, kNan);
    EXPECT_EQ(score(truth, p, 640, 1).asserted, 1.0);
}

TEST(Scorer, ToleranceScalesWithWidthAndCanBeSet) {
    const auto truth = make_truth(1);
    EXPECT_EQ(score(truth, truth, 1280, 1).tol_px, 2.0 * (1280 / 768.0));
    EXPECT_EQ(score(truth, truth, 768, 1).tol_px, 2.0);
    EXPECT_EQ(score(truth, truth, 320, 1).tol_px, 2.0);
    ScoreOptions o;
    o.tol_px = 0.5;
    EXPECT_EQ(score(truth, truth, 640, 1, o).tol_px, 0.5);
}

TEST(Scorer, PredictionColumnsMatchedByName) {
    const auto truth = make_truth(1);
    SeamTable p;
    p.has_confidence = true;
    for (auto it = truth.columns.rbegin(); it != truth.columns.rend(); ++it) p.columns.push_back(*it);
    p.columns.push_back("y999");
    for (int line = 0; line < 2; ++line) {
        SeamEntry e{1.0, {}};
        const auto& tx = truth.entries.at({0, line}).x;
        for (auto it = tx.rbegin(); it != tx.rend(); ++it) e.x.push_back(*it);
        e.x.push_back(-7);
        p.entries[{0, line}] = e;
    }
    EXPECT_EQ(score(truth, p, 640, 1).acc_both, 1.0);
}

TEST(Scorer, PercentileDefinition) {
    std::vector<double> v;
    for (int i = 0; i < 20; ++i) v.push_back(19 - i);
    EXPECT_EQ(percentile(v, 0.5), 10.0);   // sorted[int(0.5*20)] = sorted[10]
    EXPECT_EQ(percentile(v, 0.95), 19.0);  // sorted[min(19, 19)]
    EXPECT_EQ(percentile({3.0}, 0.95), 3.0);
    EXPECT_EQ(percentile({}, 0.5), kInf);
    EXPECT_EQ(percentile({1, 2, kInf}, 0.5), 2.0);
}

TEST(Scorer, JsonUsesNullForNonFinite) {
    const auto truth = make_truth(2);
    SeamTable empty;
    const Score s = score(truth, empty, 640, 0.2);
    EXPECT_EQ(s.acc_both, 0.0);
    const auto j = to_json(s);
    EXPECT_TRUE(j.at("groove_err_px_p95").is_null());
    EXPECT_TRUE(j.at("groove_err_mm_p95").is_null());
    EXPECT_EQ(j.at("frames").get<int>(), 2);
    for (const char* k : {"tol_px", "acc_both", "acc_groove", "acc_calibration", "asserted", "confident_wrong",
                          "groove_err_px_p50", "cal_err_px_p50", "cal_err_px_p95"})
        EXPECT_TRUE(j.contains(k)) << k;
}

TEST(Scorer, EmptyTruthIsAnError) {
    EXPECT_THROW(score(SeamTable{}, SeamTable{}, 640, 1), DatasetError);
}
