#include "service/daemon/frame_undistorter.hpp"

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

namespace seamtrack::service {

FrameUndistorter::FrameUndistorter(const vision::CameraGeometry& g) {
    if (!g.has_distortion()) return;
    const cv::Matx33d k(g.focal_px, 0, g.cx, 0, g.focal_px, g.cy, 0, 0, 1);
    const cv::Matx<double, 1, 5> dist(g.k1, g.k2, g.p1, g.p2, g.k3);
    cv::initUndistortRectifyMap(k, dist, cv::noArray(), k, cv::Size(g.width, g.height), CV_16SC2, map1_, map2_);
}

cv::Mat FrameUndistorter::apply(const cv::Mat& raw) const {
    cv::Mat out;
    cv::remap(raw, out, map1_, map2_, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    return out;
}

}  // namespace seamtrack::service
