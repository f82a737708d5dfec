#include "vision/lens_distortion.hpp"

#include <cmath>

namespace seamtrack::vision {

void distort_normalized(const CameraGeometry& cam, double xn, double yn, double& xd, double& yd) {
    const double r2 = xn * xn + yn * yn;
    const double radial = 1.0 + r2 * (cam.k1 + r2 * (cam.k2 + r2 * cam.k3));
    xd = xn * radial + 2.0 * cam.p1 * xn * yn + cam.p2 * (r2 + 2.0 * xn * xn);
    yd = yn * radial + cam.p1 * (r2 + 2.0 * yn * yn) + 2.0 * cam.p2 * xn * yn;
}

bool undistort_normalized(const CameraGeometry& cam, double xd, double yd, double& xn, double& yn) {
    xn = xd, yn = yd;
    if (!cam.has_distortion()) return true;
    for (int it = 0; it < 50; ++it) {
        const double r2 = xn * xn + yn * yn;
        const double radial = 1.0 + r2 * (cam.k1 + r2 * (cam.k2 + r2 * cam.k3));
        if (!(radial > 0.05)) return false;
        const double dx = 2.0 * cam.p1 * xn * yn + cam.p2 * (r2 + 2.0 * xn * xn);
        const double dy = cam.p1 * (r2 + 2.0 * yn * yn) + 2.0 * cam.p2 * xn * yn;
        const double nx = (xd - dx) / radial, ny = (yd - dy) / radial;
        const double step = std::abs(nx - xn) + std::abs(ny - yn);
        xn = nx, yn = ny;
        if (step < 1e-12) return true;
    }
    double cx = 0, cy = 0;
    distort_normalized(cam, xn, yn, cx, cy);
    return std::abs(cx - xd) + std::abs(cy - yd) < 1e-9;
}

void distort_pixel(const CameraGeometry& cam, double x, double y, double& xd, double& yd) {
    double nx = 0, ny = 0;
    distort_normalized(cam, (x - cam.cx) / cam.focal_px, (y - cam.cy) / cam.focal_px, nx, ny);
    xd = cam.cx + cam.focal_px * nx;
    yd = cam.cy + cam.focal_px * ny;
}

bool undistort_pixel(const CameraGeometry& cam, double xd, double yd, double& x, double& y) {
    double nx = 0, ny = 0;
    const bool ok = undistort_normalized(cam, (xd - cam.cx) / cam.focal_px, (yd - cam.cy) / cam.focal_px, nx, ny);
    x = cam.cx + cam.focal_px * nx;
    y = cam.cy + cam.focal_px * ny;
    return ok;
}

}  // namespace seamtrack::vision
