// Camera geometry and the line-pair model: known answers and round trips.
#include <gtest/gtest.h>

#include <cmath>

#include <Eigen/Dense>

#include "vision/camera_geometry.hpp"
#include "vision/line_model.hpp"

using namespace seamtrack::vision;

namespace {
CameraGeometry camera(double pitch) {
    CameraGeometry g;
    g.focal_px = 1700; g.cx = 319.5; g.cy = 239.5; g.height_mm = 260; g.pitch_deg = pitch; g.width = 640; g.height = 480;
    return g;
}
}  // namespace

TEST(CameraGeometry, MmPerPxMatchesTheSampleMetadata) {
    // meta.json of the sample datasets gives mm_per_px_at_ref at row 479.
    EXPECT_NEAR(camera(0).mm_per_px(479), 0.15294117647058825, 1e-12);
    EXPECT_NEAR(camera(12).mm_per_px(479), 0.1518118950062162, 1e-12);
    EXPECT_NEAR(camera(5).mm_per_px(479), 0.1516561327579615, 1e-12);
}

TEST(CameraGeometry, HorizonAndInverseDistance) {
    EXPECT_TRUE(std::isinf(camera(0).horizon_row()));
    EXPECT_EQ(camera(0).inverse_horizon_distance(240), 0.0);
    const CameraGeometry g = camera(12);
    EXPECT_NEAR(g.horizon_row(), 239.5 - 1700 / std::tan(12 * M_PI / 180), 1e-9);
    EXPECT_NEAR(g.inverse_horizon_distance(100), 1.0 / (100 - g.horizon_row()), 1e-15);
}

TEST(CameraGeometry, PlateImageRoundTrip) {
    for (double pitch : {0.0, 5.0, 12.0, 20.0, -8.0}) {
        const CameraGeometry g = camera(pitch);
        for (double x : {0.0, 123.4, 639.0})
            for (double y : {0.0, 240.0, 479.0}) {
                double X, Z, x2, y2;
                ASSERT_TRUE(g.image_to_plate(x, y, X, Z));
                ASSERT_TRUE(g.plate_to_image(X, Z, x2, y2));
                EXPECT_NEAR(x2, x, 1e-9);
                EXPECT_NEAR(y2, y, 1e-9);
            }
    }
}

TEST(CameraGeometry, RejectsNonsense) {
    CameraGeometry g = camera(0);
    EXPECT_STREQ(g.invalid_reason(), "");
    g.focal_px = -1;
    EXPECT_STRNE(g.invalid_reason(), "");
    g = camera(89);
    EXPECT_STRNE(g.invalid_reason(), "");
}

TEST(LinePairModel, Eq1RoundTripAcrossPitch) {
    for (double pitch = 1.0; pitch <= 20.0; pitch += 1.0) {
        const CameraGeometry g = camera(pitch);
        LinePairModel m = LinePairModel::for_geometry(g, 239.5);
        m.a = {210.0, 441.0};
        m.b = -0.05;
        m.k = 2e-5;
        const Eq1Params p = m.to_eq1();
        EXPECT_NEAR(p.hz, g.horizon_row(), 1e-6 * std::abs(p.hz));
        const LinePairModel back = LinePairModel::from_eq1(p, m.y0, m.xc);
        for (double y : {0.0, 100.0, 239.5, 479.0})
            for (int line = 0; line < 2; ++line) {
                // Eq 1 itself, evaluated directly.
                const double x1 = p.c / (y - p.hz) + p.S[line] * (y - p.hz) + p.td;
                EXPECT_NEAR(m.x(line, y), x1, 1e-6) << "pitch " << pitch;
                EXPECT_NEAR(back.x(line, y), x1, 1e-6);
            }
    }
}

// Two parallel plate lines, straight or curved (parabolic path), projected through the
// camera, are fitted exactly by the model (shared b, k; one a per line) at any pitch,
// including 0 where eq 1 has no finite form.
TEST(LinePairModel, ExactForProjectedPlateLinesFromPitch0To20) {
    for (double pitch : {0.0, 2.0, 5.0, 12.0, 20.0})
        for (double curv : {0.0, 2.0}) {  // 1/m
            const CameraGeometry g = camera(pitch);
            LinePairModel m = LinePairModel::for_geometry(g, 239.5);
            std::vector<std::array<double, 3>> pts;  // line, y, x
            for (int line = 0; line < 2; ++line)
                for (double y = 0; y < 480; y += 16) {
                    double X, Z;
                    g.image_to_plate(0, y, X, Z);
                    const double Xl = -15.0 + 35.0 * line + 0.05 * Z + 0.5 * curv / 1000.0 * Z * Z;
                    double x, yy;
                    g.plate_to_image(Xl, Z, x, yy);
                    pts.push_back({static_cast<double>(line), y, x});
                }
            Eigen::MatrixXd A(pts.size(), 4);
            Eigen::VectorXd rhs(pts.size());
            for (size_t i = 0; i < pts.size(); ++i) {
                const double t = pts[i][1] - m.y0, d = 1 + m.eps * t;
                A.row(i) << (pts[i][0] == 0 ? d : 0), (pts[i][0] == 1 ? d : 0), t, t * t / d;
                rhs(i) = pts[i][2];
            }
            const Eigen::Vector4d p = A.colPivHouseholderQr().solve(rhs);
            m.a = {p(0), p(1)};
            m.b = p(2) + m.eps * m.xc;
            m.k = p(3);
            for (const auto& q : pts)
                EXPECT_NEAR(m.x(static_cast<int>(q[0]), q[1]), q[2], 1e-6) << "pitch " << pitch << " curv " << curv;
        }
}

TEST(LinePairModel, OffsetThroughInvertsX) {
    LinePairModel m = LinePairModel::for_geometry(camera(12), 239.5);
    m.a = {200, 430};
    m.b = 0.1;
    m.k = -3e-5;
    for (int line = 0; line < 2; ++line)
        for (double y : {0.0, 300.0, 479.0}) EXPECT_NEAR(m.offset_through(m.x(line, y), y), m.a[line], 1e-9);
}

TEST(LinePairModel, SlopeIsTheDerivative) {
    LinePairModel m = LinePairModel::for_geometry(camera(12), 239.5);
    m.a = {200, 430};
    m.b = 0.1;
    m.k = -3e-5;
    for (double y : {10.0, 250.0, 470.0})
        EXPECT_NEAR(m.slope(1, y), (m.x(1, y + 1e-4) - m.x(1, y - 1e-4)) / 2e-4, 1e-6);
}
