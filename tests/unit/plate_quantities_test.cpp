#include "vision/plate_quantities.hpp"

#include <cmath>
#include <numbers>

#include <gtest/gtest.h>

namespace seamtrack::vision {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

CameraGeometry camera(int w, int h, double pitch_deg) {
    CameraGeometry g;
    g.width = w;
    g.height = h;
    g.cx = (w - 1) / 2.0;
    g.cy = (h - 1) / 2.0;
    g.focal_px = 1700.0 * w / 640.0;
    g.pitch_deg = pitch_deg;
    return g;
}

SceneSpec path_spec(int w, int h, double pitch_deg, double heading_deg, double curvature_per_m) {
    SceneSpec s;
    s.camera = camera(w, h, pitch_deg);
    s.heading_deg = heading_deg;
    s.curvature_per_m = curvature_per_m;
    s.drift_mm_per_frame = 0.3;
    s.calibration_wear = s.rust = s.scratches = s.nicks = s.glare = s.flame = 0;
    s.noise_sigma = 0;
    s.texture = 0;
    return s;
}

// X of line i at an image row from the generator's own per-row truth (truth_x).
double truth_x_mm(const SceneSpec& s, const SceneFrame& f, int line, int row, double* z = nullptr) {
    double X = 0, Z = 0;
    EXPECT_TRUE(s.camera.image_to_plate(f.truth_x[line][row], row, X, Z));
    if (z) *z = Z;
    return X;
}

// The helper agrees with the generator's per-row truth: offsets at the row, and
// heading / curvature from finite differences of the mapped truth_x.
TEST(PlateTruth, MatchesGeneratorRowTruth) {
    int checked = 0;
    for (double pitch : {0.0, 10.0, 20.0})
        for (double heading : {0.0, 7.0, -10.0})
            for (double curv : {0.0, 4.0, -5.0}) {
                const SceneSpec s = path_spec(640, 480, pitch, heading, curv);
                const SceneFrame f = SceneGenerator(s, 3).render(40);
                for (int row : {2, 240, 477}) {
                    SCOPED_TRACE(testing::Message() << "pitch " << pitch << " heading " << heading << " curv " << curv
                                                    << " row " << row);
                    const PlateTruth t = plate_truth_at_row(s, f, row);
                    if (!std::isfinite(f.truth_x[kCalibration][row]) || !std::isfinite(f.truth_x[kGroove][row]) ||
                        !std::isfinite(f.truth_x[kGroove][row - 2]) || !std::isfinite(f.truth_x[kGroove][row + 2]))
                        continue;
                    EXPECT_NEAR(t.offset_mm[kCalibration], truth_x_mm(s, f, kCalibration, row), 1e-9);
                    EXPECT_NEAR(t.offset_mm[kGroove], truth_x_mm(s, f, kGroove, row), 1e-9);
                    EXPECT_NEAR(t.spacing_mm, s.line_spacing_mm, 1e-9);
                    double z0, z1, z2;
                    const double x0 = truth_x_mm(s, f, kGroove, row - 2, &z0);
                    const double x1 = truth_x_mm(s, f, kGroove, row, &z1);
                    const double x2 = truth_x_mm(s, f, kGroove, row + 2, &z2);
                    EXPECT_NEAR(t.z_mm, z1, 1e-9);
                    // Exact for a parabola: the divided differences of three points.
                    const double d01 = (x0 - x1) / (z0 - z1), d12 = (x1 - x2) / (z1 - z2);
                    const double xpp = 2 * (d01 - d12) / (z0 - z2);
                    const double xp = d01 + 0.5 * xpp * (z1 - z0);  // derivative at z1
                    EXPECT_NEAR(t.heading_deg, std::atan(xp) / kDeg, 1e-6);
                    EXPECT_NEAR(t.curvature_per_m, 1000 * xpp / std::pow(1 + xp * xp, 1.5), 2e-3);
                    ++checked;
                }
            }
    EXPECT_GE(checked, 60);  // of 81: a few rows have a line out of view
}

TEST(PlateTruth, StraightDownCameraSeesHeadingAtZeroAtTheCentreRow) {
    const SceneSpec s = path_spec(640, 480, 0, 5, 3);
    const SceneFrame f = SceneGenerator(s, 1).render(0);
    // Pitch 0: the principal point looks at Z = 0, where the frame's heading is defined.
    const PlateTruth t = plate_truth_at_row(s, f, s.camera.cy);
    EXPECT_NEAR(t.z_mm, 0, 1e-12);
    EXPECT_NEAR(t.heading_deg, f.heading_deg, 1e-12);
    EXPECT_NEAR(t.offset_mm[kGroove], f.lateral_mm[kGroove], 1e-12);
    EXPECT_NEAR(t.curvature_per_m, 3 * std::pow(std::cos(5 * kDeg), 3), 1e-12);
}

}  // namespace
}  // namespace seamtrack::vision
