// Calibrated confidence: the probability that a line lies within the scoring
// tolerance, as logistic models of the detector's per-line features
// (Measurement::features). The coefficients are fitted on a generated
// training set by `seamtrack sweep --fit-confidence` and checked on separate
// test sequences (docs/accuracy.md); they live in confidence_coefficients.inc.
//
// Two models, split by the hand-set gate (docs/algorithm.md section 8): one for
// the lines the gate asserts (gate >= 0.5), one for the lines it withholds. The
// first may lower a line's probability, even below the assertion level 0.5; the
// second is capped just below 0.5. So calibration can withdraw an assertion the
// gate makes, never make one the gate withholds: on the generated sets about 85%
// of withheld-but-placed lines are right, and a model free to cross 0.5 there
// asserted twice as many wrong lines (docs/accuracy-status.md).
#pragma once

#include <array>

#include "vision/measurement.hpp"

namespace seamtrack::vision {

inline constexpr std::array<const char*, kConfidenceFeatures> kConfidenceFeatureNames{
    "coverage",     // inlier rows / rows where the line is in view
    "log_snr",      // ln(template contrast / per-row noise)
    "residual_px",  // rms residual of inlier rows
    "ambiguity",    // best rival of the coarse profile / own peak (0 without a coarse search)
    "close_rival",  // strongest parallel edge within ~3 mm / own edge
    "spacing_z",    // |spacing - mu| / sigma
    "tracked",      // 1 when measured inside a tracker's narrowed search, else 0
    "moved_px",     // how far the line moved from the tracker's prediction (0 when detecting)
    "partner_coverage",  // the other line's coverage (both share slope and bend)
    "gate",         // the hand-set product of smooth steps of the above (docs/algorithm.md 8)
};
inline constexpr int kCoverageFeature = 0;
inline constexpr int kTrackedFeature = 6;
inline constexpr int kMovedFeature = 7;
inline constexpr int kGateFeature = kConfidenceFeatures - 1;
inline constexpr double kGateAsserts = 0.5;     // the gate's own decision
inline constexpr double kWithheldMax = 0.49;    // a withheld line's probability stays below this

// 1 / (1 + exp(-(bias + weight . f))).
struct LogisticModel {
    double bias = 0;
    std::array<double, kConfidenceFeatures> weight{};
};
double logistic_probability(const ConfidenceFeatures& f, const LogisticModel& model);

struct ConfidenceModel {
    LogisticModel asserted;  // lines with gate >= kGateAsserts
    LogisticModel withheld;  // the others; result capped at kWithheldMax
};

// The model compiled into the engine.
const ConfidenceModel& fitted_confidence_model();

bool gate_asserts(const ConfidenceFeatures& f);
// The hand-set gate as a score, 1 / (1 + exp(-8 (gate - 0.5))): what the tracker ranks
// candidates by when none of them asserts (tracking_engine.cpp). The calibrated withheld
// probabilities sit at their cap there and would not tell the candidates apart, and the
// gate's ranking is the one the tracker's tests (a parallel scratch, a hidden groove) hold.
double gate_score(const ConfidenceFeatures& f);
double calibrated_confidence(const ConfidenceFeatures& f, const ConfidenceModel& model = fitted_confidence_model());

}  // namespace seamtrack::vision
