#include "vision/camera_pose.hpp"

#include <cmath>
#include <numbers>

namespace seamtrack::vision {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

Rotation3 multiply(const Rotation3& a, const Rotation3& b) {
    Rotation3 c{};
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            for (int k = 0; k < 3; ++k) c[i * 3 + j] += a[i * 3 + k] * b[k * 3 + j];
    return c;
}

}  // namespace

Rotation3 world_to_camera(const CameraAngles& a) {
    const double cr = std::cos(a.roll_deg * kDeg), sr = std::sin(a.roll_deg * kDeg);
    const double cp = std::cos(-a.pitch_deg * kDeg), sp = std::sin(-a.pitch_deg * kDeg);
    const double cy = std::cos(a.yaw_deg * kDeg), sy = std::sin(a.yaw_deg * kDeg);
    const Rotation3 ry{cr, 0, sr, 0, 1, 0, -sr, 0, cr};
    const Rotation3 rx{1, 0, 0, 0, cp, -sp, 0, sp, cp};
    const Rotation3 rz{cy, -sy, 0, sy, cy, 0, 0, 0, 1};
    const Rotation3 d{1, 0, 0, 0, -1, 0, 0, 0, -1};
    return multiply(multiply(multiply(ry, rx), rz), d);
}

CameraAngles angles_of(const Rotation3& r) {
    // M = R * diag(1, -1, -1) = Ry(roll) Rx(-pitch) Rz(yaw): its middle row is
    // (cos p sin yaw, cos p cos yaw, sin p), its last column (sin roll cos p, sin p, cos roll cos p).
    const Rotation3 m{r[0], -r[1], -r[2], r[3], -r[4], -r[5], r[6], -r[7], -r[8]};
    CameraAngles a;
    a.pitch_deg = std::asin(std::fmax(-1.0, std::fmin(1.0, m[5]))) / kDeg;
    a.yaw_deg = std::atan2(m[3], m[4]) / kDeg;
    a.roll_deg = std::atan2(m[2], m[8]) / kDeg;
    return a;
}

}  // namespace seamtrack::vision
