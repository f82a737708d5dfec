// The cameras and scenes the vision and source tests generate, built one way:
// a camera centred on the image whose focal length scales with the width, the
// scene generator's distractors switched off, the detector configured from a
// scene. Each test keeps its own parameters and seeds; only the building is here.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>

#include "vision/camera_geometry.hpp"
#include "vision/groove_detector.hpp"
#include "sim/scene_generator.hpp"

namespace seamtrack::test {

// A w x h camera with the principal point at the image centre and a focal
// length of 1700 px per 640 px of width; the rest as CameraGeometry has it.
inline vision::CameraGeometry centred_camera(int w, int h, double pitch_deg = 0.0) {
    vision::CameraGeometry g;
    g.width = w;
    g.height = h;
    g.cx = (w - 1) / 2.0;
    g.cy = (h - 1) / 2.0;
    g.focal_px = 1700.0 * w / 640.0;
    g.pitch_deg = pitch_deg;
    return g;
}

// The same, `height_mm` above the plate.
inline vision::CameraGeometry centred_camera(int w, int h, double pitch_deg, double height_mm) {
    vision::CameraGeometry g = centred_camera(w, h, pitch_deg);
    g.height_mm = height_mm;
    return g;
}

// The default scene on a w x h sensor with the principal point at its centre
// (focal length and everything else as SceneSpec has them).
inline vision::SceneSpec centred_scene(int w, int h) {
    vision::SceneSpec s;
    s.camera.width = w;
    s.camera.height = h;
    s.camera.cx = (w - 1) / 2.0;
    s.camera.cy = (h - 1) / 2.0;
    return s;
}

// No calibration-line wear, rust, scratches, nicks, glare or flame: what is
// left is the lines, the plate texture and the noise.
inline void remove_distractors(vision::SceneSpec& s) {
    s.calibration_wear = 0;
    s.rust = 0;
    s.scratches = 0;
    s.nicks = 0;
    s.glare = 0;
    s.flame = 0;
}

// A detector for the scene: its camera, and its line spacing as the prior.
inline vision::DetectorConfig detector_config_for(const vision::SceneSpec& s) {
    vision::DetectorConfig c;
    c.camera = s.camera;
    c.line_spacing_mm = s.line_spacing_mm;
    return c;
}

// The scene of the sweep's sequence 83 (`seamtrack sweep`, seed 1): a bright bevel that
// over-exposure and a glare wash out on about half its rows, with the spacing prior 15%
// off. Used by the detector's and the tracker's tests of that case.
inline vision::SceneSpec washed_out_bright_bevel() {
    using vision::GrooveStyle;
    vision::SceneSpec s;
    s.camera.width = 640;
    s.camera.height = 480;
    s.camera.focal_px = 1867.417436;
    s.camera.cx = 319.5;
    s.camera.cy = 239.5;
    s.camera.height_mm = 234.0648037;
    s.camera.pitch_deg = 0;
    s.line_spacing_mm = 29.11000143;
    s.calibration_x_mm = -8.68598203;
    s.heading_deg = 3.288876493;
    s.curvature_per_m = -4.932769618;
    s.drift_mm_per_frame = -0.03692350239;
    s.travel_mm_per_frame = 0.803421517;
    s.groove = GrooveStyle::kBevel;
    s.calibration_wear = 0.09651501226;
    s.rust = 0.07467386429;
    s.scratches = 0.8374757837;
    s.scratches_parallel = 0.35;
    s.glare = 0.7924773551;
    s.flame = 0.5076807987;
    s.noise_sigma = 2.301853582;
    s.texture = 0.8855061206;
    s.nicks = 0.05472751006;
    s.blur_px = 0.5128011831;
    s.plate_level = 82.15293907;
    s.calibration_width_mm = 1.443169383;
    s.calibration_contrast = 21.9274793;
    s.groove_width_mm = 0.2133693962;
    s.groove_contrast = 46.06752532;
    s.bevel_width_mm = 3.150375604;
    s.gap_width_mm = 4.154857882;
    s.bevel_contrast = 35.28812542;
    s.bevel_sign = 1;
    s.exposure_gain = 1.76653576;
    return s;
}
inline constexpr std::uint64_t kWashedOutBrightBevelSeed = 12696618686639373050ULL;
// Its detector: the spacing prior 15% above the plate's, as in the sweep.
inline vision::DetectorConfig washed_out_bright_bevel_config() {
    vision::DetectorConfig c = detector_config_for(washed_out_bright_bevel());
    c.line_spacing_mm = 33.42428549;
    return c;
}

// Mean |x - truth| of `line` over every `row_step`-th row where the truth is in the image,
// as the scorer measures it (score.py reads the datasets' rows, every 4th); infinite when
// no such row exists.
inline double mean_error(const vision::LinePairModel& m, const vision::SceneFrame& f, int line, int row_step = 1) {
    const auto& truth = f.truth_x[static_cast<std::size_t>(line)];
    double sum = 0;
    int n = 0;
    for (std::size_t y = 0; y < truth.size(); y += static_cast<std::size_t>(row_step)) {
        const double t = truth[y];
        if (!std::isfinite(t) || t < 0 || t >= f.image.cols) continue;
        sum += std::abs(m.x(line, static_cast<double>(y)) - t);
        ++n;
    }
    return n > 0 ? sum / n : std::numeric_limits<double>::infinity();
}

// Both lines of `m` within `tol` of the truth on this frame (mean_error over every row).
inline bool both_right(const vision::LinePairModel& m, const vision::SceneFrame& f, double tol) {
    return mean_error(m, f, vision::kCalibration) <= tol && mean_error(m, f, vision::kGroove) <= tol;
}

// Both confidences at 0.5 or more: a pair the PLC would act on (the Modbus valid bit).
inline bool pair_asserted(const vision::Measurement& m) {
    return std::min(m.confidence[vision::kCalibration], m.confidence[vision::kGroove]) >= 0.5;
}

}  // namespace seamtrack::test
