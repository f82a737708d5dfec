// Errors of the engine's plate quantities (offsets, heading, curvature at the
// torch row) against a dataset's plate_truth.csv. Self-contained: the caller
// collects one PlateTruthRow per frame from its Measurements.
#pragma once

#include <cstdint>
#include <map>

#include <nlohmann/json.hpp>

#include "dataset/dataset.hpp"

namespace seamtrack::eval {

struct PlateScore {
    int frames = 0;  // frames scored: in both tables, with finite truth and measurement
    double heading_err_deg_p50 = 0, heading_err_deg_p95 = 0, heading_err_deg_max = 0;
    double curvature_err_per_m_p50 = 0, curvature_err_per_m_p95 = 0, curvature_err_per_m_max = 0;
    double groove_err_mm_p50 = 0, groove_err_mm_p95 = 0;
    double calibration_err_mm_p50 = 0, calibration_err_mm_p95 = 0;
};

// Absolute errors over the frames of `measured` (by frame number; pass the frames the
// engine asserted, i.e. would have marked valid) that `truth` also gives. Percentiles
// as score.py's pct(); inf when nothing was scored.
PlateScore score_plate(const PlateTruthTable& truth, const std::map<std::int64_t, PlateTruthRow>& measured);

// {"frames", "heading_err_deg_p50", ...}; non-finite values become null.
nlohmann::json to_json(const PlateScore& s);

}  // namespace seamtrack::eval
