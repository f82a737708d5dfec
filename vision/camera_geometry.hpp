// Pinhole camera above the plate: the pixel <-> plate mapping the line model
// and the mm outputs are built on. Pure value type, no I/O.
#pragma once

namespace seamtrack::vision {

struct CameraGeometry {
    double focal_px = 1700.0;  // focal length in pixels
    double cx = 319.5;         // principal point, pixels
    double cy = 239.5;
    double height_mm = 260.0;  // lens to plate along the vertical
    double pitch_deg = 0.0;    // 0 = straight down, >0 = tilted forward (lines converge upwards)
    int width = 640;
    int height = 480;
    // Lens distortion (OpenCV's model: radial k1, k2, k3, tangential p1, p2) of the
    // camera's raw frames. The engine itself works on undistorted frames whose
    // pinhole is (focal_px, cx, cy) above: the service removes the distortion
    // before the engine (service/daemon/frame_undistorter.hpp), so nothing in
    // vision/ reads these except has_distortion() and vision/lens_distortion.hpp.
    double k1 = 0.0, k2 = 0.0, p1 = 0.0, p2 = 0.0, k3 = 0.0;

    double pitch_rad() const;
    // Any distortion coefficient non-zero.
    bool has_distortion() const { return k1 != 0.0 || k2 != 0.0 || p1 != 0.0 || p2 != 0.0 || k3 != 0.0; }
    // Image row of the horizon, hz = cy - f / tan(pitch). Infinite (+-inf) at pitch 0.
    double horizon_row() const;
    // 1 / (y0 - hz): zero for a camera looking straight down; the model's conditioning parameter.
    double inverse_horizon_distance(double y0) const;
    // Plate millimetres per image pixel, horizontally, at image row y.
    double mm_per_px(double y) const;
    // Plate point (X lateral mm, Z forward mm from the point under the lens) to image (x, y).
    // Returns false when the point is behind the horizon.
    bool plate_to_image(double X, double Z, double& x, double& y) const;
    // Image (x, y) to plate (X, Z). Returns false above the horizon.
    bool image_to_plate(double x, double y, double& X, double& Z) const;
    // Validation: a one-line reason when the numbers cannot describe a camera, else empty.
    const char* invalid_reason() const;
};

}  // namespace seamtrack::vision
