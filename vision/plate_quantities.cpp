#include "vision/plate_quantities.hpp"

#include <cmath>
#include <cstddef>
#include <limits>
#include <numbers>

namespace seamtrack::vision {

namespace {
constexpr double kRadToDeg = 180.0 / std::numbers::pi;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
}  // namespace

PlateQuantities plate_quantities(const CameraGeometry& cam, const LinePairModel& m, double row) {
    PlateQuantities q;
    // Row y sees the plate at depth H / den, den = cos p + eta sin p, eta = (y - cy) / f:
    //   X = (x - cx) H / (f den),  Z = H (sin p - eta cos p) / den,  dZ/dy = -H / (f den^2).
    // Differentiating X along the line x(y) and dividing by dZ/dy:
    //   dX/dZ     = (x - cx) sin p / f - x' den
    //   d2X/dZ2   = x'' f den^3 / H
    // (d/dy of dX/dZ is -x'' den: the x' sin p / f terms cancel).
    const double p = cam.pitch_rad();
    const double sp = std::sin(p);
    const double den = std::cos(p) + (row - cam.cy) / cam.focal_px * sp;
    double X = 0, Z = 0;
    if (!(den > 1e-12) || !cam.image_to_plate(cam.cx, row, X, Z)) return q;
    for (int line = 0; line < 2; ++line) {
        double Xl = 0, Zl = 0;
        cam.image_to_plate(m.x(line, row), row, Xl, Zl);
        q.offset_mm[static_cast<std::size_t>(line)] = Xl;
    }
    q.spacing_mm = q.offset_mm[kGroove] - q.offset_mm[kCalibration];
    const double t = row - m.y0;
    const double d = 1.0 + m.eps * t;
    const double x = m.x(kGroove, row);
    const double x1 = m.slope(kGroove, row);
    const double x2 = 2.0 * m.k / (d * d * d);  // d2/dt2 of k t^2 / (1 + eps t)
    const double X1 = (x - cam.cx) * sp / cam.focal_px - x1 * den;
    const double X2 = x2 * cam.focal_px * den * den * den / cam.height_mm;
    q.heading_deg = std::atan(X1) * kRadToDeg;
    q.curvature_per_m = 1000.0 * X2 / std::pow(1.0 + X1 * X1, 1.5);
    q.z_mm = Z;
    q.valid = true;
    return q;
}

PlateTruth plate_truth_at_row(const SceneSpec& spec, const SceneFrame& f, double row) {
    PlateTruth t;
    double X = 0, Z = 0;
    if (!spec.camera.image_to_plate(spec.camera.cx, row, X, Z)) {
        t.offset_mm = {kNaN, kNaN};
        t.spacing_mm = t.heading_deg = t.curvature_per_m = t.z_mm = kNaN;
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
