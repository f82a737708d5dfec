// TEMPORARY STUB so other parts link; replaced by the real detector.
#include "vision/groove_detector.hpp"

namespace seamtrack::vision {
struct GrooveDetector::Impl { DetectorConfig cfg; };
GrooveDetector::GrooveDetector(const DetectorConfig& cfg) : impl_(std::make_unique<Impl>(Impl{cfg})) {}
GrooveDetector::~GrooveDetector() = default;
const DetectorConfig& GrooveDetector::config() const { return impl_->cfg; }
Measurement GrooveDetector::detect(const cv::Mat&, std::uint64_t frame_id, const std::optional<SearchPrior>&) {
    Measurement m; m.frame_id = frame_id; return m;
}
}  // namespace seamtrack::vision
