// Calibrated confidence: the probability that a line lies within the scoring
// tolerance, as a logistic model of the detector's per-line features
// (Measurement::features). The coefficients are fitted on a generated
// training set by `seamtrack sweep --fit-confidence` and checked on separate
// test sequences (docs/accuracy.md); they live in confidence_coefficients.inc.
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

struct ConfidenceModel {
    double bias = 0;
    std::array<double, kConfidenceFeatures> weight{};
};

// The fitted model compiled into the engine.
const ConfidenceModel& fitted_confidence_model();

// 1 / (1 + exp(-(bias + weight . f))).
double calibrated_confidence(const ConfidenceFeatures& f, const ConfidenceModel& model = fitted_confidence_model());

}  // namespace seamtrack::vision
