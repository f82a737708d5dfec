// The mirrored setup (service/daemon/mirrored_setup.hpp): results on the flipped
// frame mapped back to the camera's image, and what the flip costs.
#include <gtest/gtest.h>

#include <time.h>

#include <chrono>
#include <cstdio>

#include <opencv2/core.hpp>

#include "service/daemon/mirrored_setup.hpp"

using namespace seamtrack;

TEST(MirroredSetup, TheLineModelIsMirroredAtEveryRow) {
    vision::LinePairModel m;
    m.y0 = 500;
    m.xc = 383.5;
    m.eps = 1.0 / 900;
    m.a = {300.25, 520.75};
    m.b = 0.03;
    m.k = 2e-5;
    const int width = 768;
    const vision::LinePairModel r = service::mirror_model(m, width);
    for (double y : {0.0, 100.0, 287.5, 500.0, 575.0}) {
        for (int line : {0, 1}) {
            EXPECT_NEAR(r.x(line, y), (width - 1) - m.x(line, y), 1e-9) << "line " << line << " row " << y;
            EXPECT_NEAR(r.slope(line, y), -m.slope(line, y), 1e-12);
        }
    }
    const vision::LinePairModel back = service::mirror_model(r, width);
    EXPECT_DOUBLE_EQ(back.a[0], m.a[0]);
    EXPECT_DOUBLE_EQ(back.b, m.b);
}

TEST(MirroredSetup, PlateQuantitiesChangeSignSpacingStaysADistance) {
    vision::Measurement m;
    m.offset_mm = {-17.0, 18.0};
    m.spacing_mm = 35.0;
    m.heading_deg = 2.0;
    m.curvature_per_m = 0.5;
    m.confidence = {0.9, 0.8};
    const vision::Measurement r = service::mirror_measurement(m, 768);
    EXPECT_EQ(r.offset_mm[vision::kCalibration], 17.0);
    EXPECT_EQ(r.offset_mm[vision::kGroove], -18.0);  // left of the calibration line, as in the camera's image
    EXPECT_EQ(r.spacing_mm, 35.0);
    EXPECT_EQ(r.heading_deg, -2.0);
    EXPECT_EQ(r.curvature_per_m, -0.5);
    EXPECT_EQ(r.confidence, m.confidence);
    vision::CameraGeometry g;
    g.width = 768;
    g.cx = 380.0;
    EXPECT_EQ(service::mirror_cx(g), 387.0);
}

TEST(MirroredSetup, FlipCostPerFrameIsReported) {
    cv::Mat frame(576, 768, CV_8UC1), out;
    cv::randu(frame, 0, 255);
    cv::flip(frame, out, 1);  // allocate once, as the pipeline's buffer is reused
    constexpr int kRuns = 500;
    // Wall time, and this thread's CPU time (what the flip costs when the machine is shared).
    const auto cpu_us = [] {
        timespec ts{};
        ::clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
        return ts.tv_sec * 1e6 + ts.tv_nsec / 1e3;
    };
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = cpu_us();
    for (int i = 0; i < kRuns; ++i) cv::flip(frame, out, 1);
    const double cpu = (cpu_us() - c0) / kRuns;
    const double us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count() / kRuns;
    EXPECT_EQ(out.at<std::uint8_t>(10, 0), frame.at<std::uint8_t>(10, 767));
    std::printf("cv::flip 768x576 Mono8: %.1f us per frame wall, %.1f us CPU\n", us, cpu);
    RecordProperty("flip_us", static_cast<int>(us));
    EXPECT_LT(us, 5000.0);  // a sanity bound only (shared machine, sanitizers); the figure is in the output
}
