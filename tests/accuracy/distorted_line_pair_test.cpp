// Lens distortion end to end: the camera of tests/support/calibration_scenes.hpp
// (k1 = -0.25 at 768x576) is calibrated from rendered checkerboards with
// `seamtrack calibrate`'s library, then a line-pair sequence rendered through the
// same distorting lens is measured with the recovered geometry the way the
// service does it (FrameUndistorter before the engine). The offsets at the torch
// row must be within 0.1 mm of the plate truth; the same frames measured without
// the correction show what ignoring the distortion costs (printed).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <vector>

#include "service/calibration/camera_calibration.hpp"
#include "service/daemon/frame_undistorter.hpp"
#include "sim/plate_truth.hpp"
#include "sim/scene_generator.hpp"
#include "tests/support/calibration_scenes.hpp"
#include "vision/groove_detector.hpp"
#include "vision/lens_distortion.hpp"

namespace {

using namespace seamtrack;

struct OffsetErrors {
    double mean_abs[2] = {0, 0}, max_abs[2] = {0, 0};
    int frames = 0, asserted = 0;
};

TEST(DistortedLinePair, OffsetsAtTheTorchRowWithinATenthOfAMillimetreWithTheCalibratedGeometry) {
    const vision::CameraGeometry truth = test::calibration_camera();
    const service::CalibrationResult cal = service::calibrate(
        test::render_calibration_views(truth, 0.0, 0.0, test::calibration_placements()), test::calibration_options());
    const vision::CameraGeometry measured = cal.geometry();

    vision::SceneSpec spec;
    spec.camera = truth;
    spec.line_spacing_mm = 70.0;
    spec.calibration_x_mm = -38.0;  // the lines well off the centre, where the lens bends them
    spec.heading_deg = 2.0;
    spec.curvature_per_m = 1.0;
    spec.drift_mm_per_frame = 0.3;
    spec.rust = 0.2, spec.scratches = 0.2, spec.glare = 0.0, spec.calibration_wear = 0.0;
    const vision::SceneGenerator gen(spec, 4242);

    vision::DetectorConfig dc;
    dc.camera = measured;
    dc.line_spacing_mm = spec.line_spacing_mm;
    const double torch_row = truth.height - 1.0;
    dc.torch_row = torch_row;
    vision::GrooveDetector corrected(dc), ignored(dc);
    const service::FrameUndistorter undistort(measured);
    ASSERT_TRUE(undistort.active());

    // Controls (printed): the same scene without distortion measured with the true
    // pinhole, and the distorted one corrected with the true lens.
    vision::SceneSpec pinhole_spec = spec;
    pinhole_spec.camera.k1 = pinhole_spec.camera.k2 = pinhole_spec.camera.p1 = pinhole_spec.camera.p2 =
        pinhole_spec.camera.k3 = 0;
    const vision::SceneGenerator pinhole_gen(pinhole_spec, 4242);
    vision::DetectorConfig tc = dc;
    tc.camera = truth;
    vision::GrooveDetector pinhole(tc), true_lens(tc);
    const service::FrameUndistorter undistort_true(truth);

    OffsetErrors with, without, control, with_true, points_only;
    constexpr int kFrames = 12;
    for (int n = 0; n < kFrames; ++n) {
        const vision::SceneFrame f = gen.render(static_cast<std::uint64_t>(n));
        const vision::PlateTruth t = vision::plate_truth_at_row(spec, f, torch_row);
        const auto score = [&](const vision::Measurement& m, OffsetErrors& e) {
            ++e.frames;
            if (std::min(m.confidence[0], m.confidence[1]) >= 0.5) ++e.asserted;
            for (int i = 0; i < 2; ++i) {
                const double err =
                    std::abs(m.offset_mm[static_cast<std::size_t>(i)] - t.offset_mm[static_cast<std::size_t>(i)]);
                e.mean_abs[i] += err / kFrames;
                e.max_abs[i] = std::max(e.max_abs[i], err);
            }
        };
        const vision::Measurement mc = corrected.detect(undistort.apply(f.image), static_cast<std::uint64_t>(n));
        score(mc, with);
        const vision::Measurement raw = ignored.detect(f.image, static_cast<std::uint64_t>(n));
        score(raw, without);
        // The cheaper alternative: leave the frame distorted and undistort only the
        // fitted lines' points at the torch row (the fit itself was made on bent lines).
        vision::Measurement pts = raw;
        for (std::size_t i = 0; i < 2; ++i) {
            // The raw row whose undistorted point on the fitted line is on the torch row (secant steps).
            const auto line = static_cast<int>(i);
            double xu = 0, yu = 0, X = 0, Z = 0;
            double ya = torch_row, yb = torch_row - 20.0, fa = 0, fb = 0;
            vision::undistort_pixel(measured, raw.model.x(line, ya), ya, xu, yu);
            fa = yu - torch_row;
            for (int it = 0; it < 20 && std::abs(fa) > 1e-6; ++it) {
                vision::undistort_pixel(measured, raw.model.x(line, yb), yb, xu, yu);
                fb = yu - torch_row;
                const double yn = yb - fb * (yb - ya) / (fb - fa);
                ya = yb, fa = fb, yb = yn;
            }
            vision::undistort_pixel(measured, raw.model.x(line, ya), ya, xu, yu);
            measured.image_to_plate(xu, torch_row, X, Z);
            pts.offset_mm[i] = X;
        }
        score(pts, points_only);
        const vision::SceneFrame fp = pinhole_gen.render(static_cast<std::uint64_t>(n));
        score(pinhole.detect(fp.image, static_cast<std::uint64_t>(n)), control);
        score(true_lens.detect(undistort_true.apply(f.image), static_cast<std::uint64_t>(n)), with_true);
    }
    std::printf(
        "distorted line pair, offsets at the torch row vs truth (calibration, groove), %d frames:\n"
        "  corrected:  mean %.3f, %.3f mm, max %.3f, %.3f mm, asserted %d\n"
        "  ignored:    mean %.3f, %.3f mm, max %.3f, %.3f mm, asserted %d\n",
        kFrames, with.mean_abs[0], with.mean_abs[1], with.max_abs[0], with.max_abs[1], with.asserted,
        without.mean_abs[0], without.mean_abs[1], without.max_abs[0], without.max_abs[1], without.asserted);
    std::printf("  undistorting only the fitted points at the torch row: mean %.3f, %.3f mm, max %.3f, %.3f mm\n",
                points_only.mean_abs[0], points_only.mean_abs[1], points_only.max_abs[0], points_only.max_abs[1]);
    std::printf(
        "  controls: no distortion, true pinhole: mean %.3f, %.3f mm, asserted %d; corrected with the true lens: "
        "mean %.3f, %.3f mm, asserted %d\n",
        control.mean_abs[0], control.mean_abs[1], control.asserted, with_true.mean_abs[0], with_true.mean_abs[1],
        with_true.asserted);
    // Every frame counts, asserted or not (the confidence is the detector's
    // business; on this scene it withholds a few frames even without any lens).
    EXPECT_LT(with.max_abs[1], 0.1);      // the groove
    EXPECT_LT(with.max_abs[0], 0.1);      // the calibration line
    EXPECT_GT(without.mean_abs[1], 0.3);  // the correction is what makes the difference
}

}  // namespace
