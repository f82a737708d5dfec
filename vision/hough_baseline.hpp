// The plain OpenCV pipeline a user would otherwise write (blur, Canny,
// probabilistic Hough, pick the pair by spacing, least-squares fit): the
// reference the paper's detector is compared against. Pure, single threaded
// apart from OpenCV's own internals.
#pragma once

#include <cstdint>

#include <opencv2/core/mat.hpp>

#include "vision/groove_detector.hpp"
#include "vision/measurement.hpp"

namespace seamtrack::vision {

class HoughBaseline {
public:
    explicit HoughBaseline(const DetectorConfig& cfg);

    // gray: CV_8UC1. found = false when no line pair with a plausible spacing is seen.
    Measurement detect(const cv::Mat& gray, std::uint64_t frame_id);

    const DetectorConfig& config() const { return cfg_; }

private:
    DetectorConfig cfg_;
};

}  // namespace seamtrack::vision
