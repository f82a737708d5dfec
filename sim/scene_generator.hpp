// Synthetic plate scenes with exact ground truth, for tests, benchmarks, the
// tools and the simulated camera. Deterministic for (spec, seed, frame index).
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "vision/camera_geometry.hpp"
#include "vision/line_model.hpp"

namespace seamtrack::vision {

enum class GrooveStyle : std::uint8_t { kEngraved = 0, kBevel = 1 };

struct SceneSpec {
    CameraGeometry camera;           // includes width, height
    double line_spacing_mm = 35.0;   // calibration -> groove, on the plate
    double calibration_x_mm = -17.0; // lateral position of the calibration line at Z = 0
    double heading_deg = 0.0;        // path direction vs travel at Z = 0
    double curvature_per_m = 0.0;    // path curvature (0 = straight)
    double drift_mm_per_frame = 0.0; // lateral drift of the path between frames
    double travel_mm_per_frame = 1.5;
    GrooveStyle groove = GrooveStyle::kEngraved;
    bool calibration_bright = true;  // scribed line brighter or darker than the plate
    double calibration_wear = 0.2;   // 0..1 share of the calibration line worn away
    double rust = 0.5;               // 0..1 amount of rust patches
    double scratches = 0.5;          // 0..1 density of scratches (some near-parallel to the lines)
    double glare = 0.3;              // 0..1 strength of glare blobs
    double flame = 0.0;              // 0..1 flame glare + sparks near the groove, bottom of image
    double noise_sigma = 4.0;        // sensor noise, grey levels
    bool lines_visible = true;       // false: plate without lines (negative frames)
    // Additions (defaults keep the fields above meaning what they did).
    double texture = 1.0;            // 0..1 strength of the multi-scale plate texture
    double nicks = 0.3;              // 0..1 density of small dark spots on the plate
    double blur_px = 0.6;            // optics PSF sigma in px (<= 0: none)
    // Appearance; a negative value means "drawn from the seed" in the stated range.
    double plate_level = -1;          // mean plate grey, 80..160
    double calibration_width_mm = -1; // 0.3..0.6
    double calibration_contrast = -1; // grey levels, 20..60
    double groove_width_mm = -1;      // engraved line, 0.5..1.0
    double groove_contrast = -1;      // engraved line, 40..90
    double bevel_width_mm = -1;       // bevel band, 2..4 (any value up to ~12 mm is rendered)
    double gap_width_mm = -1;         // dark gap (kerf) right of the bevel, 1..2 (up to ~5 mm)
    double bevel_contrast = -1;       // step at the bevel's edge, grey levels, 25..55
    int bevel_sign = 0;               // the bevel brighter (+1) or darker (-1) than the plate; 0: drawn
    // Widths accept any explicit value (0.2..1.5 mm and beyond); only the drawn ranges are narrow.

    // Further knobs (issue 11). Every default leaves the render bit-identical to
    // what it was before they existed.
    // Exposure: the scene radiance (plate, lines, marks, glare, flame) is multiplied by
    // exposure_gain before noise and 8-bit saturation (0.3 under-exposed .. 1.8 with
    // saturated highlights), and by a radial fall-off about the principal point,
    // 1 - 0.7 * vignetting * rho^2 (rho = 1 at the image corners).
    double exposure_gain = 1.0;
    double vignetting = 0.0;          // 0..1
    // Grinding streaks: bands of many fine parallel marks on the plate, at random
    // angles (a third of them nearly along the lines), brighter or darker overall.
    double grinding = 0.0;            // 0..1 density and strength
    double scratches_parallel = 0.35; // share of scratches running nearly along the lines
    // Motion blur during exposure: a box of this length along the image vertical
    // (the travel direction), applied to the plate (not to glare and flame),
    // after and separate from the optics blur (blur_px).
    double motion_blur_px = 0.0;
    // Quick lateral corrections: the path moves sideways relative to the camera by
    // amplitude * sin(2 pi n / period + phase) in frame n (on top of drift).
    double lateral_osc_mm = 0.0;
    double lateral_osc_period_frames = 20.0;
    double lateral_osc_phase_deg = 0.0;
};

struct SceneFrame {
    cv::Mat image;                   // CV_8UC1, camera.width x camera.height
    // Truth x per image row (size = camera.height), per line (index LineId);
    // NaN where the line is not in view.
    std::array<std::vector<double>, 2> truth_x;
    // Fraction of each line's rows where it is visibly rendered (not occluded by flame/wear).
    // Denominator: rows where the line is in view (0 when it never is).
    std::array<double, 2> visible_fraction{1.0, 1.0};
    // Additions. Per row and line: 1 where the line is in view and visibly rendered.
    std::array<std::vector<std::uint8_t>, 2> visible_rows;
    // The exact truth as the detector's model (y0 = height / 2); equals truth_x
    // wherever that is finite (paper eq 1 is exact for this path model).
    LinePairModel truth_model;
    double travel_mm = 0;             // n * travel_mm_per_frame
    std::array<double, 2> lateral_mm{0, 0};  // X of each line at Z = 0 in this frame
    double heading_deg = 0;           // path direction at Z = 0 in this frame
    double curvature_per_m = 0;
};

// The path is fixed to the plate and the camera travels straight along Z: in
// frame n the calibration line's lateral position at Z is
//   X_cal + n*drift + osc(n) + tan(heading)*(Z + T) + curvature/2*(Z + T)^2,  T = n*travel,
// with osc(n) = lateral_osc_mm * sin(2 pi n / lateral_osc_period_frames + phase),
// so heading or curvature carry the lines sideways over long sequences.
// Rust, nicks, scratches and wear are on the plate too; glare and flame are in
// image coordinates and change per frame.
class SceneGenerator {
public:
    SceneGenerator(const SceneSpec& spec, std::uint64_t seed);
    // Frame number n of the sequence (the camera has travelled n * travel_mm_per_frame).
    SceneFrame render(std::uint64_t n) const;
    const SceneSpec& spec() const { return spec_; }

private:
    SceneSpec spec_;
    std::uint64_t seed_;
};

// The share of `line`'s rows (every 4th, where its truth is inside the image) on which most
// pixels within 4 px of it are clipped white (>= 250): there the line cannot be seen. The
// sweep's "washed-out line" bucket takes the worse line (service/eval/sweep.cpp).
double washed_out_share(const SceneFrame& f, int line);

}  // namespace seamtrack::vision
