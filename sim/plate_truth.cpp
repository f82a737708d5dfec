#include "sim/plate_truth.hpp"

#include <cmath>
#include <cstddef>
#include <limits>
#include <numbers>

namespace seamtrack::vision {

namespace {
constexpr double kRadToDeg = 180.0 / std::numbers::pi;
constexpr double kNoValue = std::numeric_limits<double>::quiet_NaN();
}  // namespace

PlateTruth plate_truth_at_row(const SceneSpec& spec, const SceneFrame& f, double row) {
    PlateTruth t;
    double X = 0, Z = 0;
    if (!spec.camera.image_to_plate(spec.camera.cx, row, X, Z)) {
        t.offset_mm = {kNoValue, kNoValue};
        t.spacing_mm = t.heading_deg = t.curvature_per_m = t.z_mm = kNoValue;
        return t;
    }
    // The frame's path about Z = 0: lateral_mm, heading_deg are the path's X and
    // direction there, curvature_per_m its (constant) second derivative in 1/m.
    const double d1_0 = std::tan(f.heading_deg / kRadToDeg);
    const double kappa = f.curvature_per_m / 1000.0;  // 1/mm
    for (int i = 0; i < 2; ++i)
        t.offset_mm[static_cast<std::size_t>(i)] = f.lateral_mm[static_cast<std::size_t>(i)] + d1_0 * Z + 0.5 * kappa * Z * Z;
    t.spacing_mm = t.offset_mm[kGroove] - t.offset_mm[kCalibration];
    const double d1 = d1_0 + kappa * Z;
    t.heading_deg = std::atan(d1) * kRadToDeg;
    t.curvature_per_m = 1000.0 * kappa / std::pow(1.0 + d1 * d1, 1.5);
    t.z_mm = Z;
    return t;
}

}  // namespace seamtrack::vision
