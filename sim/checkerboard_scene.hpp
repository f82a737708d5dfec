// A printed checkerboard seen by the camera, for `seamtrack calibrate`'s tests:
// the board lying on the plate or held tilted above it, rendered through the
// camera's pinhole, pose (vision/camera_pose.hpp) and lens distortion
// (vision/lens_distortion.hpp). Pure and deterministic like the scene generator.
#pragma once

#include <cstdint>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "vision/camera_geometry.hpp"
#include "vision/camera_pose.hpp"

namespace seamtrack::vision {

struct CheckerboardSpec {
    int cols = 9, rows = 6;  // inner corners (squares: cols + 1 by rows + 1)
    double square_mm = 20.0;
};

// Where the board is, in the world frame of camera_pose.hpp (X lateral, Z
// forward of the point under the lens, Up from the plate). Flat and square to
// the travel (all angles 0), its columns of corners run across the travel and
// its first inner corner is at the far left: the board x axis is +X, its y
// axis -Z (down the image), its normal into the plate.
struct BoardPlacement {
    double x_mm = 0, z_mm = 0, up_mm = 0;  // the board's centre
    double turn_deg = 0;                   // about the vertical (a board lying askew)
    double tilt_x_deg = 0;                 // about the board's x axis (lifting its near or far edge)
    double tilt_y_deg = 0;                 // about the board's y axis (lifting its left or right edge)
};

class CheckerboardRenderer {
public:
    // `camera` gives intrinsics, distortion, height and pitch; roll and yaw come on top.
    CheckerboardRenderer(const CameraGeometry& camera, double roll_deg, double yaw_deg);
    // An 8-bit frame (camera.width x camera.height): dark plate, white paper
    // with a margin of one square, 3x3 supersampled, sensor noise from the seed.
    cv::Mat render(const CheckerboardSpec& board, const BoardPlacement& where, std::uint64_t seed,
                   double noise_sigma = 2.0) const;
    // The exact image position of each inner corner (row by row, as OpenCV orders
    // object points (i * square, j * square, 0)); false for a corner behind the camera.
    bool corners(const CheckerboardSpec& board, const BoardPlacement& where, std::vector<cv::Point2d>& out) const;

private:
    CameraGeometry cam_;
    Rotation3 r_;                   // world -> camera
    std::vector<cv::Point2f> ray_;  // undistorted normalised coordinates at pixel corners, (W+1) x (H+1)
};

}  // namespace seamtrack::vision
