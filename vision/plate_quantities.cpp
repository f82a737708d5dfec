#include "vision/plate_quantities.hpp"

#include <cmath>
#include <cstddef>
#include <numbers>

namespace seamtrack::vision {

namespace {
constexpr double kRadToDeg = 180.0 / std::numbers::pi;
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

}  // namespace seamtrack::vision
