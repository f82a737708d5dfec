// The camera's orientation above the plate, as three angles, and its rotation
// matrix. One convention for everything that places or measures a camera (the
// checkerboard renderer, `seamtrack calibrate`), consistent with
// camera_geometry.hpp: world axes X lateral (right), Z forward (travel), Up;
// with roll = yaw = 0 the rotation is exactly CameraGeometry's pinhole at pitch.
//
//   R (world -> camera) = Ry(roll) * Rx(-pitch) * Rz(yaw) * diag(1, -1, -1)
//
// - pitch: the optical axis tilted forward from straight down (as CameraGeometry).
// - yaw: rotation about the vertical; a line along the travel direction reads
//   heading +yaw in the camera's frame.
// - roll: a sideways lean about the image's vertical axis; > 0 = the image's
//   right side nearer the plate. The line model has no roll (its image rows
//   are lines of equal depth on the plate), so calibrate refuses a large one.
// Pure functions.
#pragma once

#include <array>

namespace seamtrack::vision {

struct CameraAngles {
    double pitch_deg = 0, roll_deg = 0, yaw_deg = 0;
};

using Rotation3 = std::array<double, 9>;  // row-major 3x3

// World (X, Z, Up) -> camera (x right, y down, z along the optical axis).
Rotation3 world_to_camera(const CameraAngles& a);
// The inverse of world_to_camera() for any rotation with |pitch| < 90 degrees.
CameraAngles angles_of(const Rotation3& r);

}  // namespace seamtrack::vision
