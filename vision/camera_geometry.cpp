#include "vision/camera_geometry.hpp"

#include <cmath>
#include <initializer_list>
#include <limits>
#include <numbers>

namespace seamtrack::vision {

double CameraGeometry::pitch_rad() const { return pitch_deg * std::numbers::pi / 180.0; }

double CameraGeometry::horizon_row() const {
    const double t = std::tan(pitch_rad());
    if (t == 0.0) return -std::numeric_limits<double>::infinity();
    return cy - focal_px / t;
}

double CameraGeometry::inverse_horizon_distance(double y0) const {
    // 1/(y0 - hz) = sin(p) / (f cos(p) + (y0 - cy) sin(p)): finite form, exact 0 at pitch 0.
    const double p = pitch_rad();
    return std::sin(p) / (focal_px * std::cos(p) + (y0 - cy) * std::sin(p));
}

double CameraGeometry::mm_per_px(double y) const {
    // Depth along the optical axis of the plate point seen at row y is
    // z = H / (cos p + eta sin p), eta = (y - cy) / f; dX/dx = z / f.
    const double p = pitch_rad();
    const double eta = (y - cy) / focal_px;
    return height_mm / (focal_px * (std::cos(p) + eta * std::sin(p)));
}

bool CameraGeometry::plate_to_image(double X, double Z, double& x, double& y) const {
    const double p = pitch_rad();
    const double zc = height_mm * std::cos(p) + Z * std::sin(p);
    const double yc = height_mm * std::sin(p) - Z * std::cos(p);
    if (zc <= 1e-9) return false;
    x = cx + focal_px * X / zc;
    y = cy + focal_px * yc / zc;
    return true;
}

bool CameraGeometry::image_to_plate(double x, double y, double& X, double& Z) const {
    const double p = pitch_rad();
    const double eta = (y - cy) / focal_px;
    const double den = std::cos(p) + eta * std::sin(p);
    if (den <= 1e-12) return false;
    Z = height_mm * (std::sin(p) - eta * std::cos(p)) / den;
    const double zc = height_mm / den;
    X = (x - cx) * zc / focal_px;
    return true;
}

const char* CameraGeometry::invalid_reason() const {
    if (!(focal_px > 0) || !std::isfinite(focal_px)) return "focal_px must be > 0";
    if (!(height_mm > 0) || !std::isfinite(height_mm)) return "height_mm must be > 0";
    if (!std::isfinite(cx) || !std::isfinite(cy)) return "principal point must be finite";
    if (!(pitch_deg > -60 && pitch_deg < 60)) return "pitch_deg must be within (-60, 60)";
    for (const double k : {k1, k2, p1, p2, k3})
        if (!std::isfinite(k)) return "distortion coefficients must be finite";
    if (width < 16 || height < 16 || width > 8192 || height > 8192) return "frame size must be 16..8192 px";
    // The whole image must lie below the horizon.
    if (std::isfinite(horizon_row()) && pitch_deg > 0 && horizon_row() >= -1.0) return "horizon inside the image";
    if (std::isfinite(horizon_row()) && pitch_deg < 0 && horizon_row() <= height) return "horizon inside the image";
    return "";
}

}  // namespace seamtrack::vision
