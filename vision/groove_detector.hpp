// Detection of the calibration/groove line pair in one frame, as in the paper:
// Sobel edges -> ARHT for the shared terms -> MAP Tabu search for the two
// offsets, coarse to fine (1/4, 1/2, full), then sub-pixel placement and a
// calibrated confidence per line.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>

#include <opencv2/core/mat.hpp>

#include "vision/camera_geometry.hpp"
#include "vision/measurement.hpp"

namespace seamtrack::vision {

class EdgeImage;  // vision/internal/edge_image.hpp (the tracker reads the 1/2-level edges)

struct DetectorConfig {
    CameraGeometry camera;
    double line_spacing_mm = 35.0;  // prior mu of the paper, on the plate
    double spacing_sigma_rel = 0.12;  // prior width relative to mu
    double torch_row = -1;          // image row of the torch; <0 = bottom row
    // Widest scribed line or engraved groove, edge to edge on the plate: a narrower pair of
    // opposite edges is one line (its centre is the truth), a wider one is a bevel band.
    double max_line_width_mm = 1.6;
    // Widest bevel band (plate edge to kerf): the groove's truth is the band's edge facing
    // the calibration line, so the detector looks this far left of the strongest groove
    // edge for it (at most 0.35 of the spacing).
    double max_bevel_width_mm = 13.0;
    // Of the verified hypotheses none asserts and their lower confidences are within this:
    // the one whose weaker line the gate sees better (Measurement::support) wins, not the
    // higher probability (docs/algorithm.md section 8). A pair shifted by one line, its second
    // line placed where the plate shows nothing (contrast under the noise), held 0.35-0.46
    // against the right pair's 0.22-0.44, whose calibration line stood in a glare (seed 2,
    // sweep sequence 53). 0: off.
    double withheld_tie = 0.15;
    // The full-resolution template's lone edge looked at again for the other edge of a wide
    // line beyond the template's end (SubpixelOptions::wide_second_look). false: off.
    bool wide_second_look = true;
    // A groove found on a strong edge with a barely seen edge left of it where a bevel's facing
    // edge would be (too weak to move to, well above the ripple: SubpixelFitter::
    // groove_facing_edge) is as ambiguous as a rival as strong as itself (ambiguity 1), when
    // detecting. A deep kerf beside a faint bevel band (seed 3, sweep sequence 157), or a
    // bevel washed out by a glare (sequence 23), was asserted on its far side at 0.75-0.99.
    // false: off.
    bool weak_facing_edge = true;
    // A hypothesis whose groove the 1/4-level groove-complex step moved left, onto a
    // structure the full-resolution gate sees less than this of (Measurement::support), is
    // verified where the search placed it as well, when nothing asserts yet: a grinding streak
    // in front of a wide bevel, where the prior likes the groove better, took the groove off its
    // facing edge on every frame (seed 2, sweep sequence 251). 0: off.
    double verify_unmoved_below_support = 0.1;
    std::uint64_t seed = 1;
};

// Optional narrowing from a tracker's prediction (part 2 plugs in here).
struct SearchPrior {
    LinePairModel model;
    double offset_range_px = 10;   // +- around model.a
    bool single_pass = true;       // one full-resolution fit pass (the prediction is already close)
};

class GrooveDetector {
public:
    explicit GrooveDetector(const DetectorConfig& cfg);
    ~GrooveDetector();
    GrooveDetector(const GrooveDetector&) = delete;
    GrooveDetector& operator=(const GrooveDetector&) = delete;

    // gray: CV_8UC1 of the configured size. Deterministic for (seed, frame_id).
    Measurement detect(const cv::Mat& gray, std::uint64_t frame_id,
                       const std::optional<SearchPrior>& prior = std::nullopt);

    // The same in two steps, so a tracker can score its particles on this frame's
    // 1/2-level edges before the narrowed search: prepare() builds the pyramid and
    // those edges (false when the frame is unusable), detect_prepared() runs the rest.
    bool prepare(const cv::Mat& gray, std::uint64_t frame_id);
    // Tracking: only edges within `margin_px` of the predicted lines are compacted.
    bool prepare(const cv::Mat& gray, std::uint64_t frame_id, const LinePairModel& around, double margin_px);
    const EdgeImage& half_edges() const;
    Measurement detect_prepared(const cv::Mat& gray, std::uint64_t frame_id,
                                const std::optional<SearchPrior>& prior = std::nullopt);

    // The evidence for a given pair on this frame, without moving it (e.g. the tracker's
    // prediction when it reports that instead of a measurement): features and confidence
    // exactly as detect() computes them for its own result, and the plate quantities.
    Measurement assess(const cv::Mat& gray, std::uint64_t frame_id, const LinePairModel& m);

    const DetectorConfig& config() const;

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace seamtrack::vision
