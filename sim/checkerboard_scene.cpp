#include "sim/checkerboard_scene.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>

#include "vision/lens_distortion.hpp"

namespace seamtrack::vision {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

using Vec3 = std::array<double, 3>;

Vec3 rotate_about(const Vec3& v, const Vec3& axis, double deg) {
    // Rodrigues' formula, axis a unit vector.
    const double c = std::cos(deg * kDeg), s = std::sin(deg * kDeg);
    const double d = v[0] * axis[0] + v[1] * axis[1] + v[2] * axis[2];
    const Vec3 x{axis[1] * v[2] - axis[2] * v[1], axis[2] * v[0] - axis[0] * v[2], axis[0] * v[1] - axis[1] * v[0]};
    return {v[0] * c + x[0] * s + axis[0] * d * (1 - c), v[1] * c + x[1] * s + axis[1] * d * (1 - c),
            v[2] * c + x[2] * s + axis[2] * d * (1 - c)};
}

// The board's frame in the world: first inner corner and unit axes.
struct BoardFrame {
    Vec3 origin, bx, by, bz;
};

BoardFrame board_frame(const CheckerboardSpec& b, const BoardPlacement& w) {
    Vec3 bx{1, 0, 0}, by{0, -1, 0}, bz{0, 0, -1};
    const Vec3 up{0, 0, 1};
    // Tilts about the board's own axes first, then the turn about the vertical.
    by = rotate_about(by, bx, w.tilt_x_deg), bz = rotate_about(bz, bx, w.tilt_x_deg);
    bx = rotate_about(bx, by, w.tilt_y_deg), bz = rotate_about(bz, by, w.tilt_y_deg);
    bx = rotate_about(bx, up, w.turn_deg), by = rotate_about(by, up, w.turn_deg), bz = rotate_about(bz, up, w.turn_deg);
    const double hx = 0.5 * (b.cols - 1) * b.square_mm, hy = 0.5 * (b.rows - 1) * b.square_mm;
    BoardFrame f{
        {w.x_mm - hx * bx[0] - hy * by[0], w.z_mm - hx * bx[1] - hy * by[1], w.up_mm - hx * bx[2] - hy * by[2]},
        bx,
        by,
        bz};
    return f;
}

double dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

}  // namespace

CheckerboardRenderer::CheckerboardRenderer(const CameraGeometry& camera, double roll_deg, double yaw_deg)
    : cam_(camera), r_(world_to_camera(CameraAngles{camera.pitch_deg, roll_deg, yaw_deg})) {
    const int W = cam_.width, H = cam_.height;
    ray_.resize(static_cast<std::size_t>(W + 1) * static_cast<std::size_t>(H + 1));
    for (int y = 0; y <= H; ++y)
        for (int x = 0; x <= W; ++x) {
            double xn = 0, yn = 0;
            undistort_normalized(cam_, (x - 0.5 - cam_.cx) / cam_.focal_px, (y - 0.5 - cam_.cy) / cam_.focal_px, xn,
                                 yn);
            ray_[static_cast<std::size_t>(y) * static_cast<std::size_t>(W + 1) + static_cast<std::size_t>(x)] =
                cv::Point2f(static_cast<float>(xn), static_cast<float>(yn));
        }
}

cv::Mat CheckerboardRenderer::render(const CheckerboardSpec& board, const BoardPlacement& where, std::uint64_t seed,
                                     double noise_sigma) const {
    const int W = cam_.width, H = cam_.height;
    const BoardFrame bf = board_frame(board, where);
    const Vec3 C{0, 0, cam_.height_mm};
    const Vec3 oc{bf.origin[0] - C[0], bf.origin[1] - C[1], bf.origin[2] - C[2]};
    const double num = dot(oc, bf.bz);
    const double s = board.square_mm;
    const double umin = -2 * s, umax = (board.cols + 1) * s, vmin = -2 * s,
                 vmax = (board.rows + 1) * s;  // paper: one square of margin
    const auto& R = r_;
    auto shade = [&](double xn, double yn) {
        // World ray R^T (xn, yn, 1).
        const Vec3 d{R[0] * xn + R[3] * yn + R[6], R[1] * xn + R[4] * yn + R[7], R[2] * xn + R[5] * yn + R[8]};
        const double den = dot(d, bf.bz);
        if (std::abs(den) < 1e-12) return 70.0;
        const double t = num / den;
        if (t <= 0) return 70.0;
        const Vec3 p{C[0] + t * d[0] - bf.origin[0], C[1] + t * d[1] - bf.origin[1], C[2] + t * d[2] - bf.origin[2]};
        const double u = dot(p, bf.bx), v = dot(p, bf.by);
        if (u < umin || u > umax || v < vmin || v > vmax) return 70.0;  // the plate
        if (u < -s || u > (board.cols - 1) * s + s || v < -s || v > (board.rows - 1) * s + s) return 210.0;
        const auto qi = static_cast<long>(std::floor(u / s)), qj = static_cast<long>(std::floor(v / s));
        return ((qi + qj) & 1) == 0 ? 30.0 : 210.0;
    };
    cv::Mat out(H, W, CV_8UC1);
    std::uint64_t st = seed * 0x9E3779B97F4A7C15ull + 0x632BE59BD9B4E019ull;
    auto next = [&st]() {
        st += 0x9E3779B97F4A7C15ull;
        std::uint64_t z = st;
        z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
        z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
        return z ^ (z >> 31);
    };
    const auto W1 = static_cast<std::size_t>(W + 1);
    for (int y = 0; y < H; ++y) {
        auto* row = out.ptr<std::uint8_t>(y);
        for (int x = 0; x < W; ++x) {
            const std::size_t i = static_cast<std::size_t>(y) * W1 + static_cast<std::size_t>(x);
            const cv::Point2f a = ray_[i], b = ray_[i + 1], c = ray_[i + W1], e = ray_[i + W1 + 1];
            double sum = 0;
            for (int sy = 0; sy < 3; ++sy)
                for (int sx = 0; sx < 3; ++sx) {
                    const double fx = (sx + 0.5) / 3.0, fy = (sy + 0.5) / 3.0;
                    const double xn = (1 - fy) * ((1 - fx) * a.x + fx * b.x) + fy * ((1 - fx) * c.x + fx * e.x);
                    const double yn = (1 - fy) * ((1 - fx) * a.y + fx * b.y) + fy * ((1 - fx) * c.y + fx * e.y);
                    sum += shade(xn, yn);
                }
            const std::uint64_t z = next();
            const double g = (static_cast<double>(z & 0xFFFF) + static_cast<double>((z >> 16) & 0xFFFF) +
                              static_cast<double>((z >> 32) & 0xFFFF) + static_cast<double>(z >> 48) - 131070.0) *
                             (std::sqrt(3.0) / 65536.0);
            const double v = std::clamp(sum / 9.0 + noise_sigma * g, 0.0, 255.0);
            row[x] = static_cast<std::uint8_t>(std::lround(v));
        }
    }
    return out;
}

bool CheckerboardRenderer::corners(const CheckerboardSpec& board, const BoardPlacement& where,
                                   std::vector<cv::Point2d>& out) const {
    const BoardFrame bf = board_frame(board, where);
    const auto& R = r_;
    out.clear();
    for (int j = 0; j < board.rows; ++j)
        for (int i = 0; i < board.cols; ++i) {
            const double u = i * board.square_mm, v = j * board.square_mm;
            const Vec3 p{bf.origin[0] + u * bf.bx[0] + v * bf.by[0], bf.origin[1] + u * bf.bx[1] + v * bf.by[1],
                         bf.origin[2] + u * bf.bx[2] + v * bf.by[2] - cam_.height_mm};
            const double xc = R[0] * p[0] + R[1] * p[1] + R[2] * p[2];
            const double yc = R[3] * p[0] + R[4] * p[1] + R[5] * p[2];
            const double zc = R[6] * p[0] + R[7] * p[1] + R[8] * p[2];
            if (zc <= 1e-9) return false;
            double xd = 0, yd = 0;
            distort_normalized(cam_, xc / zc, yc / zc, xd, yd);
            out.emplace_back(cam_.cx + cam_.focal_px * xd, cam_.cy + cam_.focal_px * yd);
        }
    return true;
}

}  // namespace seamtrack::vision
