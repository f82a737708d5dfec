// Lens distortion of the raw camera frames, OpenCV's model (radial k1, k2, k3,
// tangential p1, p2), on normalised image coordinates (x - cx) / f, (y - cy) / f.
// Pure functions: the scene generator renders distorted frames with them and the
// tests check the service's undistortion against them; the engine itself only
// sees undistorted frames (vision/camera_geometry.hpp).
#pragma once

#include "vision/camera_geometry.hpp"

namespace seamtrack::vision {

// The distorted normalised point of the ideal (pinhole) normalised point (xn, yn).
void distort_normalized(const CameraGeometry& cam, double xn, double yn, double& xd, double& yd);
// The inverse, by fixed-point iteration (as cv::undistortPoints, to 1e-12 or 50
// steps); returns false when it does not converge (far outside a usable lens).
bool undistort_normalized(const CameraGeometry& cam, double xd, double yd, double& xn, double& yn);

// The same on pixels, with the camera's focal_px, cx, cy on both sides.
void distort_pixel(const CameraGeometry& cam, double x, double y, double& xd, double& yd);
bool undistort_pixel(const CameraGeometry& cam, double xd, double yd, double& x, double& y);

}  // namespace seamtrack::vision
