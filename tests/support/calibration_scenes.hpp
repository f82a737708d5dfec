// Checkerboard views for the calibration tests: one camera (768x576, focal 900,
// principal point off centre, k1 = -0.25 barrel distortion, 300 mm above the
// plate at 12 degrees of pitch), the board lying flat on the plate (view 0, the
// plate view) and held tilted, raised and turned in the others.
#pragma once

#include <gtest/gtest.h>

#include <cstdint>
#include <string>
#include <vector>

#include "service/calibration/camera_calibration.hpp"
#include "sim/checkerboard_scene.hpp"

namespace seamtrack::test {

inline vision::CameraGeometry calibration_camera() {
    vision::CameraGeometry g;
    g.width = 768, g.height = 576;
    g.focal_px = 900.0, g.cx = 391.3, g.cy = 280.6;
    g.height_mm = 300.0, g.pitch_deg = 12.0;
    g.k1 = -0.25, g.k2 = 0.06, g.p1 = 0.0006, g.p2 = -0.0004, g.k3 = 0.0;
    return g;
}

inline vision::CheckerboardSpec calibration_board() { return {9, 6, 15.0}; }

// The flat view first, then the board at different tilts and places, so that
// the corners reach every part of the frame (every corner at least 12 px
// inside it, checked).
inline std::vector<vision::BoardPlacement> calibration_placements() {
    return {
        {0, 64, 0, 0, 0, 0},
        {-25, 60, 40, 10, 25, 0},
        {25, 60, 40, -10, -25, 0},
        {0, 70, 40, 0, 0, 30},
        {0, 55, 40, 5, 0, -30},
        {-30, 80, 20, 20, 20, 20},
        {30, 45, 20, -20, -20, -20},
        {30, 80, 30, 15, 15, -25},
        {-30, 45, 30, -15, -15, 25},
        {0, 60, 50, 30, 10, 10},
        {-45, 64, 0, 0, 0, 0},
        {45, 64, 10, 0, 0, 0},
        // Towards the frame's bottom (the torch row) and top, where the lens bends most.
        {0, 16, 0, 0, 0, 0},
        {-45, 18, 0, 0, 0, 0},
        {45, 18, 0, 0, 0, 0},
        {-30, 22, 30, 10, 25, 0},
        {30, 22, 30, -10, -25, 15},
        {0, 115, 0, 0, 0, 0},
        {-50, 110, 0, 10, 0, 0},
        {50, 110, 0, -10, 0, 0},
    };
}

inline std::vector<service::CalibrationView> render_calibration_views(
    const vision::CameraGeometry& cam, double roll_deg, double yaw_deg,
    const std::vector<vision::BoardPlacement>& where) {
    const vision::CheckerboardRenderer renderer(cam, roll_deg, yaw_deg);
    std::vector<service::CalibrationView> views;
    for (std::size_t i = 0; i < where.size(); ++i) {
        std::vector<cv::Point2d> c;
        EXPECT_TRUE(renderer.corners(calibration_board(), where[i], c)) << "view " << i;
        for (const cv::Point2d& p : c)
            EXPECT_TRUE(p.x > 12 && p.y > 12 && p.x < cam.width - 13 && p.y < cam.height - 13)
                << "view " << i << ": corner at " << p.x << ", " << p.y << " too near the border";
        views.push_back({"view" + std::to_string(i) + ".png",
                         renderer.render(calibration_board(), where[i], 1000 + static_cast<std::uint64_t>(i))});
    }
    return views;
}

inline service::CalibrationOptions calibration_options() {
    service::CalibrationOptions o;
    o.cols = calibration_board().cols, o.rows = calibration_board().rows, o.square_mm = calibration_board().square_mm;
    return o;
}

}  // namespace seamtrack::test
