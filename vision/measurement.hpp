// What the engine says about one frame. Plain data; no OpenCV types.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>

#include "vision/line_model.hpp"
#include "vision/stage_clock.hpp"

namespace seamtrack::vision {

// Inputs of the confidence model, per line (vision/confidence_model.hpp): what the
// detector measured about how well the line was seen and how plausible the pair is.
inline constexpr int kConfidenceFeatures = 10;
using ConfidenceFeatures = std::array<double, kConfidenceFeatures>;

enum class EngineMode : std::uint8_t { kDetecting = 0, kTracking = 1, kLost = 2 };

struct Measurement {
    std::uint64_t frame_id = 0;
    EngineMode mode = EngineMode::kDetecting;
    bool found = false;                   // a line pair was placed at all
    LinePairModel model;                  // both lines in the image
    // Per line, 0..1, from one model in every mode (confidence_model.hpp): the probability
    // that the line lies within the scoring tolerance (2 px at 768 px width, scaled above),
    // fitted on generated sequences; for lines the hand-set gate withholds it is capped at
    // 0.49, so calibration never asserts what the gate does not (docs/algorithm.md 8).
    std::array<double, 2> confidence{0, 0};
    std::array<ConfidenceFeatures, 2> features{};  // per line: the confidence model's inputs
    // Per line: how well the line itself was seen (coverage, contrast, fit), leaving out
    // rivals and the spacing. Low confidence with high support = seen, but ambiguous.
    std::array<double, 2> support{0, 0};
    // Per line: half the distance between its two edges as the full-resolution fit measured it
    // (a ridge; 0 for a step such as a bevel's facing edge), px.
    std::array<double, 2> half_width_px{0, 0};
    // Detecting: how far from the groove (px, negative = left) a barely seen edge lies that may
    // be its bevel's facing edge, the groove found being the bevel's far edge or kerf
    // (DetectorConfig::weak_facing_edge; the groove's ambiguity is 1 then); 0: none.
    double groove_alternative_px = 0;
    std::array<double, 2> offset_mm{0, 0};   // lateral plate position at the torch row, + = right of cx
    double spacing_mm = 0;                // groove minus calibration at the torch row
    double heading_deg = 0;               // groove direction on the plate vs travel, + = drifting right
    double curvature_per_m = 0;           // groove path curvature on the plate, 1/m
    double torch_row = 0;                 // image row the mm figures refer to
    StageTimes stage_ms{};                // per stage, when the caller passed a StageClock
};

// How two candidate pairs for one frame are ranked (the detector's second vote, the tracker's
// re-search of a waiting pair): the lower of the two confidences, as verify_hypotheses ranks
// its own; -1 when no pair was placed.
inline double pair_rank(const Measurement& m) { return m.found ? std::min(m.confidence[0], m.confidence[1]) : -1.0; }
// The gate's support of the less seen line (Measurement::support).
inline double min_support(const Measurement& m) { return std::min(m.support[0], m.support[1]); }

}  // namespace seamtrack::vision
