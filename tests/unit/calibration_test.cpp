// seamtrack calibrate's library (service/calibration) on rendered checkerboards
// of a known camera (tests/support/calibration_scenes.hpp): what it recovers,
// and the refusals; the pose convention (vision/camera_pose.hpp), the lens model
// (vision/lens_distortion.hpp) and the service's frame undistortion.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "service/calibration/camera_calibration.hpp"
#include "service/config/service_config.hpp"
#include "service/daemon/frame_undistorter.hpp"
#include "tests/support/calibration_scenes.hpp"
#include "tests/support/one_line_refusal.hpp"
#include "vision/camera_pose.hpp"
#include "vision/lens_distortion.hpp"

namespace {

using namespace seamtrack;

TEST(CameraPose, AtZeroRollAndYawTheRotationIsTheGeometrysPinhole) {
    vision::CameraGeometry g;
    g.pitch_deg = 14.0, g.height_mm = 280.0;
    const vision::Rotation3 r = vision::world_to_camera({14.0, 0.0, 0.0});
    for (const auto& [X, Z] : {std::pair{-30.0, 10.0}, std::pair{25.0, -40.0}, std::pair{5.0, 60.0}}) {
        const double d[3] = {X, Z, -g.height_mm};  // plate point minus camera centre (0, 0, H)
        const double xc = r[0] * d[0] + r[1] * d[1] + r[2] * d[2];
        const double yc = r[3] * d[0] + r[4] * d[1] + r[5] * d[2];
        const double zc = r[6] * d[0] + r[7] * d[1] + r[8] * d[2];
        double x = 0, y = 0;
        ASSERT_TRUE(g.plate_to_image(X, Z, x, y));
        EXPECT_NEAR(g.cx + g.focal_px * xc / zc, x, 1e-9);
        EXPECT_NEAR(g.cy + g.focal_px * yc / zc, y, 1e-9);
    }
}

TEST(CameraPose, AnglesRoundTrip) {
    for (const vision::CameraAngles a :
         {vision::CameraAngles{12, 0.7, -1.5}, vision::CameraAngles{-5, -2, 3}, vision::CameraAngles{30, 10, 20}}) {
        const vision::CameraAngles b = vision::angles_of(vision::world_to_camera(a));
        EXPECT_NEAR(b.pitch_deg, a.pitch_deg, 1e-9);
        EXPECT_NEAR(b.roll_deg, a.roll_deg, 1e-9);
        EXPECT_NEAR(b.yaw_deg, a.yaw_deg, 1e-9);
    }
}

TEST(LensDistortion, UndistortInvertsDistortAcrossTheFrame) {
    const vision::CameraGeometry g = test::calibration_camera();
    for (double x = 0; x < g.width; x += 96)
        for (double y = 0; y < g.height; y += 72) {
            double xu = 0, yu = 0, xd = 0, yd = 0;
            ASSERT_TRUE(vision::undistort_pixel(g, x, y, xu, yu));
            vision::distort_pixel(g, xu, yu, xd, yd);
            EXPECT_NEAR(xd, x, 1e-7);
            EXPECT_NEAR(yd, y, 1e-7);
        }
}

TEST(FrameUndistorter, IsInactiveWithoutDistortionAndMapsRawPixelsToThePinhole) {
    vision::CameraGeometry plain = test::calibration_camera();
    plain.k1 = plain.k2 = plain.p1 = plain.p2 = plain.k3 = 0;
    EXPECT_FALSE(service::FrameUndistorter(plain).active());

    // A bright dot at a raw (distorted) pixel lands where the pinhole puts its ray.
    const vision::CameraGeometry g = test::calibration_camera();
    const service::FrameUndistorter u(g);
    ASSERT_TRUE(u.active());
    double xu = 0, yu = 0;
    ASSERT_TRUE(vision::undistort_pixel(g, 700, 520, xu, yu));
    cv::Mat raw(g.height, g.width, CV_8UC1, cv::Scalar(0));
    cv::circle(raw, {700, 520}, 3, cv::Scalar(255), -1);
    const cv::Mat out = u.apply(raw);
    const cv::Moments m = cv::moments(out);
    ASSERT_GT(m.m00, 0);
    EXPECT_NEAR(m.m10 / m.m00, xu, 0.3);
    EXPECT_NEAR(m.m01 / m.m00, yu, 0.3);
}

TEST(Calibration, RecoversIntrinsicsDistortionAndPoseFromRenderedBoards) {
    const vision::CameraGeometry truth = test::calibration_camera();
    const double roll = 0.4, yaw = -0.6;
    const auto views = test::render_calibration_views(truth, roll, yaw, test::calibration_placements());
    const service::CalibrationResult r = service::calibrate(views, test::calibration_options());
    std::printf(
        "calibration (true -> recovered): focal %.2f -> %.2f (fx %.2f fy %.2f), cx %.2f -> %.2f, "
        "cy %.2f -> %.2f, k1 %.4f -> %.4f, k2 %.4f -> %.4f, p1 %.5f -> %.5f, p2 %.5f -> %.5f, k3 %.4f -> %.4f, height "
        "%.2f -> %.2f mm, pitch %.3f -> %.3f deg, "
        "roll %.3f -> %.3f deg, yaw %.3f -> %.3f deg, rms %.3f px, %zu views\n",
        truth.focal_px, r.focal_px, r.fx, r.fy, truth.cx, r.cx, truth.cy, r.cy, truth.k1, r.dist[0], truth.k2,
        r.dist[1], truth.p1, r.dist[2], truth.p2, r.dist[3], truth.k3, r.dist[4], truth.height_mm, r.height_mm,
        truth.pitch_deg, r.pitch_deg, roll, r.roll_deg, yaw, r.yaw_deg, r.rms_px, r.views.size());
    EXPECT_NEAR(r.focal_px, truth.focal_px, 0.005 * truth.focal_px);
    EXPECT_NEAR(r.cx, truth.cx, 2.0);
    EXPECT_NEAR(r.cy, truth.cy, 2.0);
    EXPECT_NEAR(r.dist[0], truth.k1, 0.1 * std::abs(truth.k1));
    EXPECT_NEAR(r.height_mm, truth.height_mm, 1.0);
    EXPECT_NEAR(r.pitch_deg, truth.pitch_deg, 0.2);
    EXPECT_NEAR(r.roll_deg, roll, 0.2);
    EXPECT_NEAR(r.yaw_deg, yaw, 0.2);
    EXPECT_LT(r.rms_px, 0.2);

    // The config block round-trips through the key table.
    service::ServiceConfig cfg;
    cfg.geometry = r.geometry();
    const std::string yaml = service::section_yaml(cfg, "geometry");
    const service::ServiceConfig back = service::parse_config_yaml(yaml, "calibrated.yaml");
    EXPECT_NO_THROW(service::validate(back));
    EXPECT_EQ(back.geometry.k1, r.dist[0]);
    EXPECT_EQ(back.geometry.focal_px, r.focal_px);
    EXPECT_EQ(back.geometry.width, 768);
}

std::string refusal(const std::vector<service::CalibrationView>& views, const service::CalibrationOptions& o) {
    return test::one_line_refusal<service::CalibrationRefused>([&] { service::calibrate(views, o); });
}

TEST(Calibration, RefusesAViewWithoutABoardNamingIt) {
    auto views = test::render_calibration_views(test::calibration_camera(), 0, 0, test::calibration_placements());
    views[3].name = "shots/blank.png";
    views[3].gray.setTo(cv::Scalar(90));
    const std::string m = refusal(views, test::calibration_options());
    EXPECT_NE(m.find("no 9x6 board found in shots/blank.png"), std::string::npos) << m;
}

TEST(Calibration, RefusesTooFewViewsSayingHowManyAreNeeded) {
    auto where = test::calibration_placements();
    where.resize(3);
    const std::string m =
        refusal(test::render_calibration_views(test::calibration_camera(), 0, 0, where), test::calibration_options());
    EXPECT_NE(m.find("too few views: 3 given, calibration needs at least 5"), std::string::npos) << m;
}

TEST(Calibration, RefusesAReprojectionRmsAboveTheLimit) {
    auto o = test::calibration_options();
    o.max_rms_px = 0.001;  // no real fit is this good: the refusal path, naming the worst view
    const std::string m =
        refusal(test::render_calibration_views(test::calibration_camera(), 0, 0, test::calibration_placements()), o);
    EXPECT_NE(m.find("reprojection RMS"), std::string::npos) << m;
    EXPECT_NE(m.find("worst view"), std::string::npos) << m;
}

TEST(Calibration, RefusesARolledMountSayingHowFarToCorrectIt) {
    const std::string m =
        refusal(test::render_calibration_views(test::calibration_camera(), 2.5, 0, test::calibration_placements()),
                test::calibration_options());
    EXPECT_NE(m.find("pose refused: roll 2.5"), std::string::npos) << m;
    EXPECT_NE(m.find("raise the camera's right side (image +x) by 2.5"), std::string::npos) << m;
}

TEST(Calibration, RefusesAYawedMountSayingHowFarToTurnIt) {
    const std::string m =
        refusal(test::render_calibration_views(test::calibration_camera(), 0, -3.0, test::calibration_placements()),
                test::calibration_options());
    EXPECT_NE(m.find("pose refused: yaw -3.0"), std::string::npos) << m;
    EXPECT_NE(m.find("counter-clockwise"), std::string::npos) << m;
}

TEST(Calibration, PrintableBoardHasTheSquaresAtTrueSize) {
    const std::string svg = service::checkerboard_svg(9, 6, 15);
    EXPECT_NE(svg.find("width=\"180mm\""), std::string::npos);
    std::size_t rects = 0;
    for (std::size_t p = 0; (p = svg.find("fill=\"black\"", p)) != std::string::npos; ++p) ++rects;
    EXPECT_EQ(rects, 35u);  // 10 x 7 squares, half of them black
}

}  // namespace
