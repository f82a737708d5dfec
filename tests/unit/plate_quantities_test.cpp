#include "vision/plate_quantities.hpp"
#include "sim/plate_truth.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <utility>
#include <numbers>

#include <gtest/gtest.h>

#include "tests/support/vision_scenes.hpp"

namespace seamtrack::vision {
namespace {

using test::centred_camera;
using test::remove_distractors;

constexpr double kDeg = std::numbers::pi / 180.0;

SceneSpec path_spec(int w, int h, double pitch_deg, double heading_deg, double curvature_per_m) {
    SceneSpec s;
    s.camera = centred_camera(w, h, pitch_deg);
    s.heading_deg = heading_deg;
    s.curvature_per_m = curvature_per_m;
    s.drift_mm_per_frame = 0.3;
    remove_distractors(s);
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

// The engine's computation on the exact model reproduces the truth at the torch row:
// straight, angled and curved paths, pitch 0..20, torch row at the bottom, middle and
// top, two frame sizes.
TEST(PlateQuantities, ExactModelGivesTruthAtTheTorchRow) {
    int checked = 0;
    for (auto [w, h] : {std::pair{640, 480}, std::pair{1280, 1024}})
        for (double pitch : {0.0, 10.0, 20.0})
            for (double heading : {0.0, 10.0, -10.0, 4.0})
                for (double curv : {0.0, 5.0, -5.0, 3.5}) {
                    const SceneSpec s = path_spec(w, h, pitch, heading, curv);
                    // Frame 0 and a later one (the path has moved under the camera).
                    for (std::uint64_t n : {0u, 120u}) {
                        const SceneFrame f = SceneGenerator(s, 5).render(n);
                        for (double row : {h - 1.0, 0.5 * (h - 1), 0.0, 0.8 * h}) {
                            SCOPED_TRACE(testing::Message() << w << "x" << h << " pitch " << pitch << " heading "
                                                            << heading << " curv " << curv << " frame " << n
                                                            << " row " << row);
                            const PlateTruth t = plate_truth_at_row(s, f, row);
                            const PlateQuantities q = plate_quantities(s.camera, f.truth_model, row);
                            ASSERT_TRUE(q.valid);
                            EXPECT_NEAR(q.z_mm, t.z_mm, 1e-9);
                            EXPECT_NEAR(q.offset_mm[kCalibration], t.offset_mm[kCalibration], 1e-6);
                            EXPECT_NEAR(q.offset_mm[kGroove], t.offset_mm[kGroove], 1e-6);
                            EXPECT_NEAR(q.spacing_mm, t.spacing_mm, 1e-6);
                            EXPECT_NEAR(q.heading_deg, t.heading_deg, 0.05);
                            EXPECT_NEAR(q.curvature_per_m, t.curvature_per_m,
                                        std::max(0.05, 0.02 * std::abs(t.curvature_per_m)));
                            // Far tighter in fact: the computation is exact.
                            EXPECT_NEAR(q.heading_deg, t.heading_deg, 1e-6);
                            EXPECT_NEAR(q.curvature_per_m, t.curvature_per_m, 1e-6);
                            ++checked;
                        }
                    }
                }
    EXPECT_EQ(checked, 2 * 3 * 4 * 4 * 2 * 4);
}

// Any model (not only the generator's): the analytic derivatives equal finite
// differences of the model's rows mapped to the plate.
TEST(PlateQuantities, AgreesWithFiniteDifferencesOfTheMappedModel) {
    for (double pitch : {0.0, 6.0, 20.0})
        for (double row : {0.0, 100.0, 479.0}) {
            const CameraGeometry cam = centred_camera(640, 480, pitch);
            LinePairModel m = LinePairModel::for_geometry(cam, 239.5);
            m.a = {250.0, 420.0};
            m.b = -0.07;
            m.k = 3e-4;
            const PlateQuantities q = plate_quantities(cam, m, row);
            ASSERT_TRUE(q.valid);
            const double hstep = 0.5;
            double X[3], Z[3];
            for (int i = 0; i < 3; ++i) {
                const double y = row + (i - 1) * hstep;
                ASSERT_TRUE(cam.image_to_plate(m.x(kGroove, y), y, X[i], Z[i]));
            }
            const double d01 = (X[0] - X[1]) / (Z[0] - Z[1]), d12 = (X[1] - X[2]) / (Z[1] - Z[2]);
            const double xpp = 2 * (d01 - d12) / (Z[0] - Z[2]);
            const double xp = d01 + 0.5 * xpp * (Z[1] - Z[0]);
            SCOPED_TRACE(testing::Message() << "pitch " << pitch << " row " << row);
            EXPECT_NEAR(q.heading_deg, std::atan(xp) / kDeg, 1e-5);
            EXPECT_NEAR(q.curvature_per_m, 1000 * xpp / std::pow(1 + xp * xp, 1.5),
                        1e-3 * std::abs(q.curvature_per_m) + 1e-4);
            EXPECT_NEAR(q.offset_mm[kGroove], X[1], 1e-9);
            EXPECT_NEAR(q.z_mm, Z[1], 1e-9);
        }
}

TEST(PlateQuantities, RowAboveTheHorizonIsInvalid) {
    const CameraGeometry cam = centred_camera(640, 480, 20);
    LinePairModel m = LinePairModel::for_geometry(cam, 239.5);
    const PlateQuantities q = plate_quantities(cam, m, cam.horizon_row() - 1);
    EXPECT_FALSE(q.valid);
    EXPECT_EQ(q.heading_deg, 0);
    EXPECT_EQ(q.offset_mm[kGroove], 0);
    EXPECT_TRUE(std::isnan(plate_truth_at_row(SceneSpec{cam}, SceneFrame{}, cam.horizon_row() - 1).heading_deg));
}

}  // namespace
}  // namespace seamtrack::vision
