// The plain OpenCV pipeline a user would otherwise write (blur, Canny,
// probabilistic Hough, pick the pair by spacing, least-squares fit): the
// reference the paper's detector is compared against (seam_bench), not part
// of the engine. Pure, single threaded apart from OpenCV's own internals.
#pragma once

#include <cstdint>

#include <opencv2/core/mat.hpp>

#include "vision/groove_detector.hpp"
#include "vision/measurement.hpp"

namespace seamtrack::vision {

struct HoughOptions {
    // Low thresholds find faint scribed lines (~20 grey levels) but pass plate
    // texture too; {50, 150} is the textbook choice: faster, misses faint lines.
    double canny_low = 15, canny_high = 45;
};

class HoughBaseline {
public:
    explicit HoughBaseline(const DetectorConfig& cfg, const HoughOptions& opt = {});

    // gray: CV_8UC1. found = false when no line pair with a plausible spacing is seen.
    Measurement detect(const cv::Mat& gray, std::uint64_t frame_id) const;

    const DetectorConfig& config() const { return cfg_; }

private:
    DetectorConfig cfg_;
    HoughOptions opt_;
};

}  // namespace seamtrack::vision
