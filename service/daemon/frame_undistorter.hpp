// Removes the lens distortion of a raw camera frame before the engine sees it:
// the engine's line model (eq 1) and its millimetres hold for a pinhole, and
// with k1 = -0.25 at 768x576 a line near the image border bends by several
// pixels. The maps are made once from the geometry (cv::initUndistortRectifyMap
// onto the pinhole focal_px, cx, cy: the same camera matrix on both sides), and
// each frame is one cv::remap (bilinear, fixed-point maps): about 1.45 ms of
// CPU per 768x576 frame on the reference machine, half a detection and more
// than the 0.3 ms aimed for (seam_bench BM_Undistort, docs/performance.md;
// undistorting only the fitted points is cheaper but inaccurate). With every
// coefficient 0 there are no maps and apply() is never called: the frames reach
// the engine untouched, bit for bit.
#pragma once

#include <opencv2/core/mat.hpp>

#include "vision/camera_geometry.hpp"

namespace seamtrack::service {

class FrameUndistorter {
public:
    explicit FrameUndistorter(const vision::CameraGeometry& geometry);
    // False when the geometry has no distortion: frames pass as they are.
    bool active() const { return !map1_.empty(); }
    // The undistorted frame (CV_8UC1, same size) in a new buffer: the caller may
    // keep the result (the snapshot does) while the next frame is corrected.
    cv::Mat apply(const cv::Mat& raw) const;

private:
    cv::Mat map1_, map2_;
};

}  // namespace seamtrack::service
