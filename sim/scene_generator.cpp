#include "sim/scene_generator.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>

#include "vision/lens_distortion.hpp"

namespace seamtrack::vision {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kPi = std::numbers::pi;

// Purpose tags: each random stream is keyed by (seed, tag, ...) so adding a
// distractor never shifts the random numbers of another.
enum Tag : std::uint64_t {
    kTagParams = 1,
    kTagTexture,
    kTagRustMask,
    kTagRustTex,
    kTagWear,
    kTagNicks,
    kTagScratches,
    kTagGlare,
    kTagGlareFrame,
    kTagFlame,
    kTagSparks,
    kTagNoise,
    kTagGrinding,  // new tags go last: the values above key existing streams
};

std::uint64_t mix64(std::uint64_t z) {
    z += 0x9E3779B97F4A7C15ull;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}
std::uint64_t hash_of(std::uint64_t a, std::uint64_t b, std::uint64_t c = 0, std::uint64_t d = 0) {
    return mix64(mix64(mix64(mix64(a) ^ b) ^ c) ^ d);
}
std::uint64_t as_key(std::int64_t v) { return static_cast<std::uint64_t>(v); }

// splitmix64 stream: small, fast, and identical on every platform (unlike std:: distributions).
struct Rng {
    std::uint64_t s;
    explicit Rng(std::uint64_t seed) : s(seed) {}
    std::uint64_t next() {
        s += 0x9E3779B97F4A7C15ull;
        std::uint64_t z = s;
        z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
        z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
        return z ^ (z >> 31);
    }
    double uni() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
    double uni(double a, double b) { return a + (b - a) * uni(); }
    double gauss() {
        const double u1 = std::max(uni(), 1e-300);
        return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * kPi * uni());
    }
    int poisson(double lambda) {
        if (lambda <= 0) return 0;
        if (lambda > 40) return std::max(0, static_cast<int>(std::lround(lambda + std::sqrt(lambda) * gauss())));
        const double l = std::exp(-lambda);
        int k = 0;
        for (double p = uni(); p > l; p *= uni()) ++k;
        return k;
    }
};

double smooth01(double f) { return f * f * (3.0 - 2.0 * f); }
double smoothstep(double e0, double e1, double v) { return smooth01(std::clamp((v - e0) / (e1 - e0), 0.0, 1.0)); }
double overlap(double a, double b, double lo, double hi) { return std::max(0.0, std::min(b, hi) - std::max(a, lo)); }

double lattice(std::uint64_t seed, std::int64_t i, std::int64_t j) {
    // One mix per lattice point (hot path): odd multipliers keep (i, j) pairs apart.
    const std::uint64_t h = mix64(seed ^ (as_key(i) * 0x9E3779B97F4A7C15ull) ^ (as_key(j) * 0xC2B2AE3D27D4EB4Full));
    return static_cast<double>(h >> 11) * 0x1.0p-52 - 1.0;  // [-1, 1)
}

// Sample points of the coarse octaves along a row: x = 0, 8, 16, ..., W - 1.
int coarse_samples(int W) { return W <= 1 ? 1 : (W - 2) / 8 + 2; }

// Adds the summed coarse octaves, interpolated between samples, to out; clears them.
void flush_coarse(float* out, int W, std::vector<float>& c) {
    if (W == 1) out[0] += c[0];
    for (int k = 0, xs = 0; xs < W - 1; ++k, xs += 8) {
        const int xe = std::min(xs + 8, W - 1);
        const float v0 = c[static_cast<std::size_t>(k)], v1 = c[static_cast<std::size_t>(k) + 1];
        const float step = (v1 - v0) / static_cast<float>(xe - xs);
        const int end = xe == W - 1 ? W : xe;  // the last span includes the last pixel
        for (int x = xs; x < end; ++x) out[x] += v0 + step * static_cast<float>(x - xs);
    }
    std::fill(c.begin(), c.end(), 0.0f);
}

// Value noise in [-1, 1] along one image row, whose plate points are
// (X0 + x * dX, Zp). Only the lattice columns the row crosses are
// interpolated in Z, so a pixel costs one interpolation per octave.
// Adds weight * noise to out (fine octaves) or to coarse (see flush_coarse).
// Returns false (and adds nothing) when the lattice is finer than ~1.5 px.
bool noise_row(float* out, int W, double X0, double dX, double Zp, double scale, std::uint64_t seed,
               std::vector<float>& cols, float weight, std::vector<float>& coarse) {
    const double du = dX / scale;
    if (du > 1.5) return false;
    // Fade octaves approaching the pixel size instead of aliasing them.
    const float w = weight * static_cast<float>(std::clamp(1.5 - du, 0.0, 1.0));
    const double v = Zp / scale;
    const double jf = std::floor(v);
    const auto j = static_cast<std::int64_t>(jf);
    const double fz = smooth01(v - jf);
    const double u0 = X0 / scale;
    const auto i0 = static_cast<std::int64_t>(std::floor(u0));
    const auto i1 = static_cast<std::int64_t>(std::floor(u0 + du * (W - 1))) + 1;
    cols.resize(static_cast<std::size_t>(i1 - i0 + 3));
    for (std::int64_t i = i0; i <= i1 + 2; ++i) {
        const double a = lattice(seed, i, j);
        cols[static_cast<std::size_t>(i - i0)] = static_cast<float>(a + (lattice(seed, i, j + 1) - a) * fz);
    }
    const double base = u0 - static_cast<double>(i0);  // >= 0
    if (du < 1.0 / 16.0) {
        // Coarse octave (cell >= 16 px): exact samples every 8 px, summed over
        // octaves and interpolated linearly by flush_coarse; invisible, far cheaper.
        const int K = coarse_samples(W);
        for (int k = 0; k < K; ++k) {
            const double u = base + du * std::min(8 * k, W - 1);
            const double fi = std::floor(u);
            const auto c = static_cast<std::size_t>(fi);
            const auto sf = static_cast<float>(u - fi);
            coarse[static_cast<std::size_t>(k)] += w * (cols[c] + (cols[c + 1] - cols[c]) * (sf * sf * (3.0f - 2.0f * sf)));
        }
        return true;
    }
    // Walk the lattice incrementally (no floor per pixel); two spare columns
    // absorb rounding drift of the running fraction.
    double fr = base;
    std::size_t k = 0;
    if (fr >= 1.0) fr -= 1.0, k = 1;
    for (int x = 0; x < W; ++x) {
        const float c0 = cols[k], c1 = cols[k + 1];
        const auto sf = static_cast<float>(fr);
        out[x] += w * (c0 + (c1 - c0) * (sf * sf * (3.0f - 2.0f * sf)));
        fr += du;
        while (fr >= 1.0) fr -= 1.0, ++k;
    }
    return true;
}

// Appearance drawn once per (spec, seed): stable along the sequence.
struct Look {
    double plate = 120, tex_amp = 10;
    double cal_w = 0.45, cal_c = 40;
    double eng_w = 0.7, eng_c = 60;
    double bev_w = 3, gap_w = 1.5, bev_d0 = 30, bev_d1 = 10, gap_level = 30;
    double rust_depth = 0.3, rust_tex = 15;
};

Look draw_look(const SceneSpec& s, std::uint64_t seed) {
    Rng r(hash_of(seed, kTagParams));
    Look l;
    auto pick = [&](double given, double lo, double hi) {
        const double v = r.uni(lo, hi);  // always drawn, so overriding one field keeps the others
        return given >= 0 ? given : v;
    };
    l.plate = pick(s.plate_level, 80, 160);
    l.tex_amp = r.uni(10, 20) * std::clamp(s.texture, 0.0, 1.0);
    l.cal_w = pick(s.calibration_width_mm, 0.3, 0.6);
    l.cal_c = pick(s.calibration_contrast, 20, 60);
    l.eng_w = pick(s.groove_width_mm, 0.5, 1.0);
    l.eng_c = pick(s.groove_contrast, 40, 90);
    l.bev_w = pick(s.bevel_width_mm, 2, 4);
    l.gap_w = pick(s.gap_width_mm, 1, 2);
    // A bevel faces the light differently from the flat plate: a step at its
    // edge, then shading that fades across the band.
    const double drawn_sign = r.uni() < 0.5 ? -1.0 : 1.0;
    const double sign = s.bevel_sign > 0 ? 1.0 : s.bevel_sign < 0 ? -1.0 : drawn_sign;
    l.bev_d0 = sign * pick(s.bevel_contrast, 25, 55);
    l.bev_d1 = l.bev_d0 * r.uni(0.2, 0.9);
    l.gap_level = r.uni(10, 40);
    l.rust_depth = r.uni(0.2, 0.45);
    l.rust_tex = r.uni(10, 22);
    return l;
}

// Path on the plate, in plate coordinates (Zp = Z + travel): lateral X of the
// calibration line and its derivative.
struct Path {
    double x0, tan_h, kappa;  // kappa in 1/mm
    double X(double Zp) const { return x0 + tan_h * Zp + 0.5 * kappa * Zp * Zp; }
    double dX(double Zp) const { return tan_h + kappa * Zp; }
};

// Calibration line wear along the plate: 40 mm cells each holding a few worn
// intervals (gaps or faded stretches), worn length ~ wear * 40 mm.
// Returns the line's amplitude factor in [0, 1].
double wear_factor(double wear, std::uint64_t seed, double Zp) {
    if (wear <= 0) return 1.0;
    constexpr double kCell = 40.0, kRamp = 0.6;
    const auto m = static_cast<std::int64_t>(std::floor(Zp / kCell));
    double amp = 1.0;
    for (std::int64_t c = m - 1; c <= m + 1; ++c) {
        Rng r(hash_of(seed, kTagWear, as_key(c)));
        const double total = std::min(kCell, kCell * std::min(wear, 1.0) * r.uni(0.5, 1.5));
        const int K = 1 + static_cast<int>(r.uni() * 3.0);
        const double len = total / K;
        for (int k = 0; k < K; ++k) {
            const double s0 = c * kCell + r.uni(-0.5 * len, kCell - 0.5 * len);
            const double a = r.uni() < 0.6 ? 0.0 : r.uni(0.15, 0.5);
            const double inside = std::clamp(std::min(Zp - s0, s0 + len - Zp) / kRamp + 0.5, 0.0, 1.0);
            amp = std::min(amp, 1.0 - smooth01(inside) * (1.0 - a));
        }
    }
    return amp;
}

// Distance from p to segment ab, and the position t in [0, 1] along it.
double seg_dist(double px, double py, double ax, double ay, double bx, double by, double& t) {
    const double vx = bx - ax, vy = by - ay;
    const double l2 = vx * vx + vy * vy;
    t = l2 > 0 ? std::clamp(((px - ax) * vx + (py - ay) * vy) / l2, 0.0, 1.0) : 0.0;
    const double dx = px - (ax + t * vx), dy = py - (ay + t * vy);
    return std::sqrt(dx * dx + dy * dy);
}

// Anti-aliased segment of width w px (coverage falls off over 1 px), value added
// with the given amplitude, tapered towards the ends.
void draw_segment(cv::Mat& img, double ax, double ay, double bx, double by, double w, double amp, bool taper) {
    const double r = 0.5 * w + 1.0;
    const int x0 = std::max(0, static_cast<int>(std::floor(std::min(ax, bx) - r)));
    const int x1 = std::min(img.cols - 1, static_cast<int>(std::ceil(std::max(ax, bx) + r)));
    const int y0 = std::max(0, static_cast<int>(std::floor(std::min(ay, by) - r)));
    const int y1 = std::min(img.rows - 1, static_cast<int>(std::ceil(std::max(ay, by) + r)));
    const double thin = std::min(1.0, w);  // sub-pixel scratches are fainter, not wider
    const double vx = bx - ax, vy = by - ay;
    for (int y = y0; y <= y1; ++y) {
        auto* row = img.ptr<float>(y);
        // Only the columns within r of the segment on this row.
        int xa = x0, xb = x1;
        if (std::abs(vy) > 1e-9) {
            const double ta = std::clamp((y - r - ay) / vy, 0.0, 1.0), tb = std::clamp((y + r - ay) / vy, 0.0, 1.0);
            const double xl = ax + std::min(ta, tb) * vx, xr = ax + std::max(ta, tb) * vx;
            xa = std::max(x0, static_cast<int>(std::floor(std::min(xl, xr) - r)));
            xb = std::min(x1, static_cast<int>(std::ceil(std::max(xl, xr) + r)));
        }
        for (int x = xa; x <= xb; ++x) {
            double t = 0;
            const double d = seg_dist(x, y, ax, ay, bx, by, t);
            const double cov = std::clamp(0.5 * std::max(w, 1.0) + 0.5 - d, 0.0, 1.0) * thin;
            if (cov <= 0) continue;
            const double tp = taper ? std::sqrt(std::max(0.0, std::sin(kPi * t))) : 1.0;
            row[x] += static_cast<float>(amp * cov * tp);
        }
    }
}

void draw_disc(cv::Mat& img, double cxp, double cyp, double radius, double factor) {
    const double r = radius + 1.0;
    const int x0 = std::max(0, static_cast<int>(std::floor(cxp - r)));
    const int x1 = std::min(img.cols - 1, static_cast<int>(std::ceil(cxp + r)));
    const int y0 = std::max(0, static_cast<int>(std::floor(cyp - r)));
    const int y1 = std::min(img.rows - 1, static_cast<int>(std::ceil(cyp + r)));
    for (int y = y0; y <= y1; ++y) {
        auto* row = img.ptr<float>(y);
        for (int x = x0; x <= x1; ++x) {
            const double d = std::hypot(x - cxp, y - cyp);
            const double cov = std::clamp(radius + 0.5 - d, 0.0, 1.0);
            if (cov > 0) row[x] *= static_cast<float>(1.0 - cov * (1.0 - factor));
        }
    }
}

// Separable gaussian light blob added to the image (saturation happens at the end).
void add_blob(cv::Mat& img, double mx, double my, double sx, double sy, double amp, std::vector<float>& gx) {
    if (amp <= 0 || sx <= 0 || sy <= 0) return;
    gx.resize(static_cast<std::size_t>(img.cols));
    for (int x = 0; x < img.cols; ++x) gx[static_cast<std::size_t>(x)] = static_cast<float>(std::exp(-0.5 * std::pow((x - mx) / sx, 2)));
    for (int y = 0; y < img.rows; ++y) {
        const double ay = amp * std::exp(-0.5 * std::pow((y - my) / sy, 2));
        if (ay < 0.05) continue;
        auto* row = img.ptr<float>(y);
        const auto a = static_cast<float>(ay);
        for (int x = 0; x < img.cols; ++x) row[x] += a * gx[static_cast<std::size_t>(x)];
    }
}

// Separable gaussian with mirrored borders, done here rather than with
// cv::GaussianBlur so scene rendering stays single threaded and exact-repeatable.
void gaussian_blur(cv::Mat& img, double sigma) {
    const int r = std::max(1, static_cast<int>(std::ceil(3.0 * sigma)));
    std::vector<float> k(static_cast<std::size_t>(2 * r + 1));
    double sum = 0;
    for (int t = -r; t <= r; ++t) sum += std::exp(-0.5 * t * t / (sigma * sigma));
    for (int t = -r; t <= r; ++t) k[static_cast<std::size_t>(t + r)] = static_cast<float>(std::exp(-0.5 * t * t / (sigma * sigma)) / sum);
    const int W = img.cols, H = img.rows;
    auto mirror = [](int i, int n) {
        if (n == 1) return 0;
        while (i < 0 || i >= n) i = i < 0 ? -i - 1 : 2 * n - i - 1;
        return i;
    };
    // Horizontal pass in place (each row is copied into a padded buffer first).
    std::vector<float> pad(static_cast<std::size_t>(W + 2 * r));
    for (int y = 0; y < H; ++y) {
        auto* row = img.ptr<float>(y);
        for (int x = -r; x < W + r; ++x) pad[static_cast<std::size_t>(x + r)] = row[mirror(x, W)];
        std::fill(row, row + W, 0.0f);
        for (int t = 0; t <= 2 * r; ++t) {
            const float kt = k[static_cast<std::size_t>(t)];
            const float* p = pad.data() + t;
            for (int x = 0; x < W; ++x) row[x] += kt * p[x];
        }
    }
    // Vertical pass in place: rows above y are already overwritten, so their
    // originals are kept in a ring of r + 1 rows (no full-size temporary).
    const auto Wz = static_cast<std::size_t>(W);
    std::vector<float> ring(static_cast<std::size_t>(r + 1) * Wz), acc(Wz);
    for (int y = 0; y < H; ++y) {
        float* row = img.ptr<float>(y);
        std::copy(row, row + W, ring.begin() + static_cast<std::ptrdiff_t>(static_cast<std::size_t>(y % (r + 1)) * Wz));
        std::fill(acc.begin(), acc.end(), 0.0f);
        for (int t = -r; t <= r; ++t) {
            const int m = mirror(y + t, H);
            const float* in = m > y ? img.ptr<float>(m) : ring.data() + static_cast<std::size_t>(m % (r + 1)) * Wz;
            const float kt = k[static_cast<std::size_t>(t + r)];
            for (std::size_t x = 0; x < Wz; ++x) acc[x] += kt * in[x];
        }
        std::copy(acc.begin(), acc.end(), row);
    }
}

// The plate region the image covers (bounding box of the corners' plate points),
// with the plate scale at the principal point's row. ok = false when no corner
// maps to the plate (all above the horizon).
struct PlateView {
    double Zmin = 0, Zmax = 0, Xmin = 0, Xmax = 0;
    double mm_c = 0;      // mm per px at the principal point's row
    double ref_area = 0;  // plate area the image covers, straight-down estimate
    bool ok = false;
};

PlateView plate_view(const CameraGeometry& cam, int W, int H) {
    PlateView v;
    double Zmin = std::numeric_limits<double>::infinity(), Zmax = -Zmin, Xmin = Zmin, Xmax = -Zmin;
    for (double cyy : {0.0, H - 1.0})
        for (double cxx : {0.0, W - 1.0}) {
            double X = 0, Z = 0;
            if (!cam.image_to_plate(cxx, cyy, X, Z)) continue;
            Zmin = std::min(Zmin, Z), Zmax = std::max(Zmax, Z), Xmin = std::min(Xmin, X), Xmax = std::max(Xmax, X);
        }
    v.Zmin = Zmin, v.Zmax = Zmax, v.Xmin = Xmin, v.Xmax = Xmax;
    v.mm_c = cam.mm_per_px(cam.cy);
    v.ref_area = W * H * v.mm_c * v.mm_c;
    v.ok = std::isfinite(Zmin) && std::isfinite(Xmin);
    return v;
}

// Lateral offset of the path in frame n: drift plus the quick lateral corrections.
double path_x0(const SceneSpec& s, std::uint64_t n) {
    const double nd = static_cast<double>(n);
    double x0 = s.calibration_x_mm + nd * s.drift_mm_per_frame;
    if (s.lateral_osc_mm != 0 && s.lateral_osc_period_frames > 0)
        x0 += s.lateral_osc_mm * std::sin(2.0 * kPi * nd / s.lateral_osc_period_frames + s.lateral_osc_phase_deg * kPi / 180.0);
    return x0;
}

// One grinding band on the plate: a rectangle (centre, direction of the marks,
// half length along them, half width across) of fine parallel marks.
struct GrindBand {
    double Xc = 0, Zc = 0;      // plate coordinates (Zp, fixed to the plate)
    double sn = 0, cs = 1;      // direction of the marks: (sin, cos) of the angle from the travel axis Z
    double half_len = 50, half_wid = 10;
    double pitch = 0.5;         // mm across between marks (lattice cell)
    double along = 15;          // mm along over which a mark's strength changes
    double amp = 10, offset = 0.5;  // grey levels; offset: the band's overall brightening (+) or darkening (-)
    std::uint64_t seed = 0;
};

// The bands whose rectangle may reach into the view, from plate cells of 80 mm
// (so bands move with the plate and appear the same in every frame that sees them).
std::vector<GrindBand> grinding_bands(double grinding, std::uint64_t seed, const PlateView& view, double T) {
    std::vector<GrindBand> bands;
    if (grinding <= 0 || !view.ok) return bands;
    constexpr double kCell = 80.0, kReach = 110.0;  // reach: the largest half length plus margin
    const double lam = std::min(4.0 * grinding / view.ref_area * kCell * kCell, 20.0);
    const auto j0 = static_cast<std::int64_t>(std::floor((view.Zmin - kReach + T) / kCell));
    const auto j1 = static_cast<std::int64_t>(std::floor((view.Zmax + kReach + T) / kCell));
    const auto i0 = static_cast<std::int64_t>(std::floor((view.Xmin - kReach) / kCell));
    const auto i1 = static_cast<std::int64_t>(std::floor((view.Xmax + kReach) / kCell));
    for (std::int64_t j = j0; j <= j1; ++j)
        for (std::int64_t i = i0; i <= i1; ++i) {
            Rng r(hash_of(seed, kTagGrinding, as_key(i), as_key(j)));
            const int nb = r.poisson(lam);
            for (int q = 0; q < nb; ++q) {
                GrindBand b;
                b.Xc = (i + r.uni()) * kCell;
                b.Zc = (j + r.uni()) * kCell;
                const double ang = r.uni() < 0.35 ? r.uni(-0.12, 0.12) : r.uni(0, kPi);
                b.sn = std::sin(ang), b.cs = std::cos(ang);
                b.half_len = 0.5 * r.uni(40, 200);
                b.half_wid = 0.5 * r.uni(4, 35);
                b.pitch = r.uni(0.25, 1.0);
                b.along = r.uni(5, 30);
                b.amp = grinding * r.uni(8, 25);
                b.offset = (r.uni() < 0.5 ? -1.0 : 1.0) * r.uni(0.3, 0.8);
                b.seed = r.next();
                const double reach = b.half_len + b.half_wid;
                if (b.Zc - T + reach < view.Zmin || b.Zc - T - reach > view.Zmax || b.Xc + reach < view.Xmin ||
                    b.Xc - reach > view.Xmax)
                    continue;
                bands.push_back(b);
            }
        }
    return bands;
}

// Columns x in [lo, hi] of a row where |p + q x| <= h (empty: lo > hi).
void band_columns(double p, double q, double h, int W, int& lo, int& hi) {
    if (std::abs(q) < 1e-12) {
        lo = std::abs(p) <= h ? 0 : W;
        hi = W - 1;
        return;
    }
    const double xa = (-h - p) / q, xb = (h - p) / q;
    lo = std::max(lo, static_cast<int>(std::ceil(std::min(xa, xb))));
    hi = std::min(hi, static_cast<int>(std::floor(std::max(xa, xb))));
}

// Adds the grinding bands to the plate image. Per pixel, (u, v) are the plate
// coordinates along and across the marks; the marks are value noise with cells
// `pitch` across and `along` along (two octaves, faded where finer than the pixels).
void add_grinding(cv::Mat& img, const CameraGeometry& cam, const std::vector<double>& rowZ,
                  const std::vector<double>& rowS, double T, const std::vector<GrindBand>& bands) {
    const int W = img.cols, H = img.rows;
    for (const GrindBand& b : bands) {
        constexpr std::array<std::pair<double, double>, 2> kOct{{{1.0, 1.0}, {0.43, 0.5}}};  // scale, weight
        for (int y = 0; y < H; ++y) {
            const double Z = rowZ[static_cast<std::size_t>(y)];
            if (!std::isfinite(Z)) continue;
            const double mmpx = rowS[static_cast<std::size_t>(y)];
            const double dX0 = (0.0 - cam.cx) * mmpx - b.Xc, dZ = Z + T - b.Zc;
            const double pu = dX0 * b.sn + dZ * b.cs, qu = mmpx * b.sn;
            const double pv = dX0 * b.cs - dZ * b.sn, qv = mmpx * b.cs;
            int lo = 0, hi = W - 1;
            band_columns(pu, qu, b.half_len, W, lo, hi);
            if (lo > hi) continue;
            band_columns(pv, qv, b.half_wid, W, lo, hi);
            if (lo > hi) continue;
            double wo[2];
            for (std::size_t o = 0; o < kOct.size(); ++o)
                wo[o] = kOct[o].second * std::clamp(1.5 - mmpx / (b.pitch * kOct[o].first), 0.0, 1.0);
            auto* row = img.ptr<float>(y);
            for (int x = lo; x <= hi; ++x) {
                const double u = pu + qu * x, v = pv + qv * x;
                double m = 0;
                for (std::size_t o = 0; o < kOct.size(); ++o) {
                    if (wo[o] <= 0) continue;
                    const double gv = v / (b.pitch * kOct[o].first), gu = u / (b.along * kOct[o].first);
                    const double fv = std::floor(gv), fu = std::floor(gu);
                    const auto iv = static_cast<std::int64_t>(fv), iu = static_cast<std::int64_t>(fu);
                    const double sv = smooth01(gv - fv), su = smooth01(gu - fu);
                    const std::uint64_t sd = b.seed + o;
                    const double a0 = lattice(sd, iv, iu), a1 = lattice(sd, iv + 1, iu);
                    const double c0 = lattice(sd, iv, iu + 1), c1 = lattice(sd, iv + 1, iu + 1);
                    const double lo_u = a0 + (a1 - a0) * sv, hi_u = c0 + (c1 - c0) * sv;
                    m += wo[o] * (lo_u + (hi_u - lo_u) * su);
                }
                const double edge = smoothstep(0.0, 0.2, 1.0 - std::abs(v) / b.half_wid) *
                                    smoothstep(0.0, 0.25, 1.0 - std::abs(u) / b.half_len);
                row[x] += static_cast<float>(b.amp * (b.offset + m) * edge);
            }
        }
    }
}

// Motion blur: a box of `len` px along the image vertical (exact pixel overlaps of
// [-len/2, len/2], mirrored borders).
void motion_blur_vertical(cv::Mat& img, double len) {
    if (!(len > 1.0)) return;  // a box shorter than a pixel is the identity
    const int r = static_cast<int>(std::ceil(0.5 * len + 0.5));
    std::vector<float> k(static_cast<std::size_t>(2 * r + 1));
    for (int t = -r; t <= r; ++t)
        k[static_cast<std::size_t>(t + r)] =
            static_cast<float>(overlap(t - 0.5, t + 0.5, -0.5 * len, 0.5 * len) / len);
    const int W = img.cols, H = img.rows;
    auto mirror = [](int i, int n) {
        if (n == 1) return 0;
        while (i < 0 || i >= n) i = i < 0 ? -i - 1 : 2 * n - i - 1;
        return i;
    };
    const cv::Mat src = img.clone();
    for (int y = 0; y < H; ++y) {
        auto* row = img.ptr<float>(y);
        std::fill(row, row + W, 0.0f);
        for (int t = -r; t <= r; ++t) {
            const float kt = k[static_cast<std::size_t>(t + r)];
            if (kt <= 0) continue;
            const auto* in = src.ptr<float>(mirror(y + t, H));
            for (int x = 0; x < W; ++x) row[x] += kt * in[x];
        }
    }
}

// Exposure: gain times the radial fall-off 1 - 0.7 v rho^2 about the principal point.
void apply_exposure(cv::Mat& img, const CameraGeometry& cam, double gain, double vignetting) {
    const double v = std::clamp(vignetting, 0.0, 1.0);
    if (gain == 1.0 && v <= 0) return;
    const int W = img.cols, H = img.rows;
    double r2max = 0;
    for (double cxx : {0.0, W - 1.0})
        for (double cyy : {0.0, H - 1.0}) r2max = std::max(r2max, (cxx - cam.cx) * (cxx - cam.cx) + (cyy - cam.cy) * (cyy - cam.cy));
    const double kv = r2max > 0 ? 0.7 * v / r2max : 0.0;
    for (int y = 0; y < H; ++y) {
        auto* row = img.ptr<float>(y);
        const double dy2 = (y - cam.cy) * (y - cam.cy);
        for (int x = 0; x < W; ++x) {
            const double f = gain * (1.0 - kv * ((x - cam.cx) * (x - cam.cx) + dy2));
            row[x] = static_cast<float>(row[x] * f);
        }
    }
}

// What every layer of one frame shares: the scene, its look, where the path is
// and which plate strip each image row sees.
struct FrameContext {
    const SceneSpec& s;
    const CameraGeometry& cam;
    std::uint64_t seed = 0;
    std::uint64_t n = 0;  // frame number
    int W = 1, H = 1;
    Look look;
    double T = 0;  // travel, mm
    Path path;
    std::array<double, 2> line_off{0.0, 0.0};  // lateral offset of each line from the path
    // Per row: plate Z, plate mm per px (NaN at or above the horizon), so a pixel maps to X = (x - cx) * mmpx.
    std::vector<double> rowZ, rowS;
};

FrameContext frame_context(const SceneSpec& s, std::uint64_t seed, std::uint64_t n) {
    const CameraGeometry& cam = s.camera;
    const int W = std::clamp(cam.width, 1, 8192);
    const int H = std::clamp(cam.height, 1, 8192);
    const double T = static_cast<double>(n) * s.travel_mm_per_frame;
    FrameContext c{s, cam, seed, n, W, H, draw_look(s, seed), T,
                   Path{path_x0(s, n), std::tan(s.heading_deg * kPi / 180.0), s.curvature_per_m / 1000.0},
                   {0.0, s.line_spacing_mm}, {}, {}};
    c.rowZ.assign(static_cast<std::size_t>(H), kNaN);
    c.rowS.assign(static_cast<std::size_t>(H), kNaN);
    for (int y = 0; y < H; ++y) {
        double X = 0, Z = 0;
        if (cam.image_to_plate(cam.cx, y, X, Z)) {
            c.rowZ[static_cast<std::size_t>(y)] = Z;
            c.rowS[static_cast<std::size_t>(y)] = cam.mm_per_px(y);
        }
    }
    return c;
}

// The path's pose in this frame and the truth x of each line per row.
void place_truth(const FrameContext& c, SceneFrame& f) {
    const int H = c.H, W = c.W;
    f.travel_mm = c.T;
    for (int i = 0; i < 2; ++i) {
        f.truth_x[static_cast<std::size_t>(i)].assign(static_cast<std::size_t>(H), kNaN);
        f.visible_rows[static_cast<std::size_t>(i)].assign(static_cast<std::size_t>(H), 0);
        f.lateral_mm[static_cast<std::size_t>(i)] = c.path.X(c.T) + c.line_off[static_cast<std::size_t>(i)];
    }
    f.heading_deg = std::atan(c.path.dX(c.T)) * 180.0 / kPi;
    f.curvature_per_m = c.s.curvature_per_m;
    if (!c.s.lines_visible) return;
    for (int y = 0; y < H; ++y) {
        const double Z = c.rowZ[static_cast<std::size_t>(y)];
        if (!std::isfinite(Z)) continue;
        for (int i = 0; i < 2; ++i) {
            double x = 0, yy = 0;
            if (!c.cam.plate_to_image(c.path.X(Z + c.T) + c.line_off[static_cast<std::size_t>(i)], Z, x, yy)) continue;
            if (x >= -0.5 && x <= W - 0.5) f.truth_x[static_cast<std::size_t>(i)][static_cast<std::size_t>(y)] = x;
        }
    }
}

// Exact model of the truth, computed in the model's own well-conditioned
// terms (no detour through eq 1, whose c blows up as pitch -> 0). With
// D = f cos p + (y - cy) sin p:  x - cx = X(Z) D / H,  dZ/dy = -H f / D^2, so
//   a_i = cx + X_i(Z0) D0 / H,  dx_0/dy = -X'(Z0) f / D0 + X_0(Z0) sin p / H,
//   k = K = c / u0^3 = kappa H f^2 / (2 D0^3).
LinePairModel truth_model(const FrameContext& c) {
    const CameraGeometry& cam = c.cam;
    const Path& path = c.path;
    const double T = c.T;
    const double y0 = c.H / 2.0;
    const double fl = cam.focal_px, Hc = cam.height_mm, p = cam.pitch_rad();
    const double D0 = fl * std::cos(p) + (y0 - cam.cy) * std::sin(p);
    const double Z0 = Hc * (fl * std::sin(p) - (y0 - cam.cy) * std::cos(p)) / D0;
    LinePairModel m = LinePairModel::for_geometry(cam, y0);
    for (int i = 0; i < 2; ++i)
        m.a[static_cast<std::size_t>(i)] = cam.cx + (path.X(Z0 + T) + c.line_off[static_cast<std::size_t>(i)]) * D0 / Hc;
    const double B0 = -path.dX(Z0 + T) * fl / D0 + path.X(Z0 + T) * std::sin(p) / Hc;
    m.b = B0 - m.eps * (m.a[0] - m.xc);
    m.k = 0.5 * path.kappa * Hc * fl * fl / (D0 * D0 * D0);
    return m;
}

// The bare plate: its grey level and multi-scale texture on every row
// (rows above the horizon are plain plate grey).
void paint_plate(const FrameContext& c, cv::Mat& img) {
    const int W = c.W;
    std::vector<float> cols;
    std::vector<float> coarse(static_cast<std::size_t>(coarse_samples(W)), 0.0f);
    const std::uint64_t tex_seed = hash_of(c.seed, kTagTexture);
    // Octaves of plate texture: mill-scale grain up to slow brightness waves (mm, weight).
    constexpr std::array<std::pair<double, float>, 5> kTex{{{0.35, 0.5f}, {1.2, 0.5f}, {4.0, 0.45f}, {15.0, 0.6f}, {50.0, 0.8f}}};
    for (int y = 0; y < c.H; ++y) {
        auto* row = img.ptr<float>(y);
        const double Z = c.rowZ[static_cast<std::size_t>(y)];
        const double mmpx = c.rowS[static_cast<std::size_t>(y)];
        if (!std::isfinite(Z)) {
            std::fill(row, row + W, static_cast<float>(c.look.plate));
            continue;
        }
        const double Zp = Z + c.T;
        const double X0 = (0.0 - c.cam.cx) * mmpx;
        std::fill(row, row + W, 0.0f);
        if (c.look.tex_amp > 0) {
            for (std::size_t o = 0; o < kTex.size(); ++o)
                noise_row(row, W, X0, mmpx, Zp, kTex[o].first, tex_seed + o, cols, kTex[o].second, coarse);
            flush_coarse(row, W, coarse);
        }
        const auto tex_amp = static_cast<float>(c.look.tex_amp), plate = static_cast<float>(c.look.plate);
        for (int x = 0; x < W; ++x) row[x] = plate + tex_amp * row[x];
    }
}

// Rust patches on the plate: a ragged mask darkens the plate and
// carries a texture of its own.
void add_rust(const FrameContext& c, cv::Mat& img) {
    const double rust = std::clamp(c.s.rust, 0.0, 1.0);
    if (!(rust > 0)) return;
    const int W = c.W;
    const double rust_th = 0.75 - 1.1 * rust;  // rust 0.5 covers roughly a quarter of the plate
    std::vector<float> cols;
    std::vector<float> tmp(static_cast<std::size_t>(W)), rt(static_cast<std::size_t>(W));
    std::vector<float> coarse(static_cast<std::size_t>(coarse_samples(W)), 0.0f);
    const std::uint64_t rust_seed = hash_of(c.seed, kTagRustMask);
    const std::uint64_t rtex_seed = hash_of(c.seed, kTagRustTex);
    for (int y = 0; y < c.H; ++y) {
        const double Z = c.rowZ[static_cast<std::size_t>(y)];
        if (!std::isfinite(Z)) continue;
        auto* row = img.ptr<float>(y);
        const double mmpx = c.rowS[static_cast<std::size_t>(y)];
        const double Zp = Z + c.T;
        const double X0 = (0.0 - c.cam.cx) * mmpx;
        std::fill(tmp.begin(), tmp.end(), 0.0f);
        noise_row(tmp.data(), W, X0, mmpx, Zp, 25.0, rust_seed, cols, 0.7f, coarse);
        noise_row(tmp.data(), W, X0, mmpx, Zp, 6.0, rust_seed + 1, cols, 0.35f, coarse);
        noise_row(tmp.data(), W, X0, mmpx, Zp, 1.5, rust_seed + 2, cols, 0.15f, coarse);  // ragged edges
        flush_coarse(tmp.data(), W, coarse);
        bool any = false;
        for (int x = 0; x < W && !any; ++x) any = tmp[static_cast<std::size_t>(x)] > rust_th;
        if (!any) continue;
        std::fill(rt.begin(), rt.end(), 0.0f);
        noise_row(rt.data(), W, X0, mmpx, Zp, 0.3, rtex_seed, cols, 0.6f, coarse);
        noise_row(rt.data(), W, X0, mmpx, Zp, 1.1, rtex_seed + 1, cols, 0.5f, coarse);
        flush_coarse(rt.data(), W, coarse);
        for (int x = 0; x < W; ++x) {
            const auto m = static_cast<float>(smoothstep(rust_th, rust_th + 0.2, tmp[static_cast<std::size_t>(x)]));
            if (m <= 0) continue;
            row[x] = row[x] * (1.0f - m * static_cast<float>(c.look.rust_depth)) +
                     m * static_cast<float>(c.look.rust_tex) * rt[static_cast<std::size_t>(x)];
        }
    }
}

// The two lines on one row: exact area coverage of each profile piece
// over the pixel's footprint across the line (perpendicular distance d, mm).
void paint_lines_row(const FrameContext& c, float* row, double Zp, double mmpx) {
    const SceneSpec& s = c.s;
    const Look& look = c.look;
    const CameraGeometry& cam = c.cam;
    const int W = c.W;
    const double wear = wear_factor(s.calibration_wear, c.seed, Zp);
    const double cosr = 1.0 / std::sqrt(1.0 + c.path.dX(Zp) * c.path.dX(Zp));
    const double half = 0.5 * mmpx * cosr;
    const double bevel_dir = s.line_spacing_mm >= 0 ? 1.0 : -1.0;
    for (int i = 0; i < 2; ++i) {
        const double Xl = c.path.X(Zp) + c.line_off[static_cast<std::size_t>(i)];
        double lo_mm = 0, hi_mm = 0;
        if (i == kCalibration) {
            lo_mm = -0.5 * look.cal_w, hi_mm = 0.5 * look.cal_w;
        } else if (s.groove == GrooveStyle::kEngraved) {
            lo_mm = -0.5 * look.eng_w, hi_mm = 0.5 * look.eng_w;
        } else {
            // The band lies on the far side from the calibration line.
            lo_mm = bevel_dir > 0 ? 0.0 : -(look.bev_w + look.gap_w);
            hi_mm = bevel_dir > 0 ? look.bev_w + look.gap_w : 0.0;
        }
        const double xa = cam.cx + (Xl + lo_mm / cosr) / mmpx - 2.0;
        const double xb = cam.cx + (Xl + hi_mm / cosr) / mmpx + 2.0;
        if (xb < 0 || xa > W - 1) continue;
        const int x0 = std::max(0, static_cast<int>(std::floor(xa)));
        const int x1 = std::min(W - 1, static_cast<int>(std::ceil(xb)));
        for (int x = x0; x <= x1; ++x) {
            const double d = ((x - cam.cx) * mmpx - Xl) * cosr;
            const double a = d - half, b = d + half, len = b - a;
            const double bg = row[x];
            double delta = 0;
            if (i == kCalibration) {
                const double cov = overlap(a, b, lo_mm, hi_mm) / len;
                delta = (s.calibration_bright ? 1.0 : -bg / look.plate) * look.cal_c * wear * cov;
            } else if (s.groove == GrooveStyle::kEngraved) {
                delta = -bg / look.plate * look.eng_c * overlap(a, b, lo_mm, hi_mm) / len;
            } else {
                // Bevel: linear shading d0 -> d1 over [0, bev_w], then the gap
                // (in the band's own direction, mirrored for a negative spacing).
                const double a2 = bevel_dir > 0 ? a : -b, b2 = bevel_dir > 0 ? b : -a;
                const double u0 = std::max(a2, 0.0), u1 = std::min(b2, look.bev_w);
                if (u1 > u0) {
                    const double slope = (look.bev_d1 - look.bev_d0) / look.bev_w;
                    delta += look.bev_d0 * (u1 - u0) + 0.5 * slope * (u1 * u1 - u0 * u0);
                }
                delta += (look.gap_level - bg) * overlap(a2, b2, look.bev_w, look.bev_w + look.gap_w);
                delta /= len;
            }
            row[x] = static_cast<float>(bg + delta);
        }
    }
}

void paint_lines(const FrameContext& c, cv::Mat& img) {
    if (!c.s.lines_visible) return;
    for (int y = 0; y < c.H; ++y) {
        const double Z = c.rowZ[static_cast<std::size_t>(y)];
        if (!std::isfinite(Z)) continue;
        paint_lines_row(c, img.ptr<float>(y), Z + c.T, c.rowS[static_cast<std::size_t>(y)]);
    }
}

// Sparse plate marks: the nicks, then the scratches of one plate cell
// (cell i across, j along the plate, `cell` mm square).
void add_cell_marks(const FrameContext& c, cv::Mat& img, std::int64_t i, std::int64_t j, double cell, double lam_n,
                    double lam_s, double scratch_par, double mm_c) {
    const CameraGeometry& cam = c.cam;
    const int W = c.W, H = c.H;
    const double T = c.T;
    Rng rn(hash_of(c.seed, kTagNicks, as_key(i), as_key(j)));
    const int nn = rn.poisson(lam_n);
    for (int q = 0; q < nn; ++q) {
        const double X = (i + rn.uni()) * cell, Zp = (j + rn.uni()) * cell;
        const double r_mm = rn.uni(0.1, 0.5), factor = rn.uni(0.35, 0.8);
        double px = 0, py = 0;
        if (!cam.plate_to_image(X, Zp - T, px, py)) continue;
        if (px < -20 || py < -20 || px > W + 20 || py > H + 20) continue;
        draw_disc(img, px, py, r_mm / cam.mm_per_px(py), factor);
    }
    Rng rs(hash_of(c.seed, kTagScratches, as_key(i), as_key(j)));
    const int ns = rs.poisson(lam_s);
    for (int q = 0; q < ns; ++q) {
        const double X = (i + rs.uni()) * cell, Zp = (j + rs.uni()) * cell;
        // A third run nearly along the lines (the travel direction), the rest anywhere.
        const double ang = rs.uni() < scratch_par ? rs.uni(-0.1, 0.1) : rs.uni(0, kPi);
        const double L = rs.uni(10.0, 150.0) * mm_c;
        const double w_mm = rs.uni(0.08, 0.25) * (mm_c / 0.15);
        const double amp = (rs.uni() < 0.5 ? -1.0 : 1.0) * rs.uni(10, 45);
        const double Xb = X + L * std::sin(ang), Zb = Zp + L * std::cos(ang);
        double ax = 0, ay = 0, bx = 0, by = 0;
        if (!cam.plate_to_image(X, Zp - T, ax, ay) || !cam.plate_to_image(Xb, Zb - T, bx, by)) continue;
        if (std::max(ax, bx) < -2 || std::min(ax, bx) > W + 2 || std::max(ay, by) < -2 || std::min(ay, by) > H + 2) continue;
        const double wpx = w_mm / cam.mm_per_px(0.5 * (ay + by));
        draw_segment(img, ax, ay, bx, by, wpx, amp, true);
    }
}

// Sparse plate marks (nicks, scratches) live in plate cells so they move
// with the plate; the cell size depends on the camera only.
void add_plate_marks(const FrameContext& c, const PlateView& view, cv::Mat& img) {
    const double nicks = std::clamp(c.s.nicks, 0.0, 1.0), scratches = std::clamp(c.s.scratches, 0.0, 1.0);
    const double scratch_par = std::clamp(c.s.scratches_parallel, 0.0, 1.0);
    if (!(nicks > 0 || scratches > 0) || c.W <= 1 || c.H <= 1 || !view.ok) return;
    const double mm_c = view.mm_c;
    const double Lmax = 150.0 * mm_c;
    const double Zmin = view.Zmin - Lmax, Zmax = view.Zmax + Lmax, Xmin = view.Xmin - Lmax, Xmax = view.Xmax + Lmax;
    const double area = (Zmax - Zmin) * (Xmax - Xmin);
    const double cell = std::max({20.0, std::sqrt(area / 400.0), Lmax / 4});
    // Densities per plate area; at knob 1 about 60 scratches and 80 nicks per image area.
    const double lam_s = std::min(60.0 * scratches / view.ref_area * cell * cell, 50.0);
    const double lam_n = std::min(80.0 * nicks / view.ref_area * cell * cell, 50.0);
    const auto j0 = static_cast<std::int64_t>(std::floor((Zmin + c.T) / cell));
    const auto j1 = static_cast<std::int64_t>(std::floor((Zmax + c.T) / cell));
    const auto i0 = static_cast<std::int64_t>(std::floor(Xmin / cell));
    const auto i1 = static_cast<std::int64_t>(std::floor(Xmax / cell));
    for (std::int64_t j = j0; j <= j1; ++j)
        for (std::int64_t i = i0; i <= i1; ++i) add_cell_marks(c, img, i, j, cell, lam_n, lam_s, scratch_par, mm_c);
}

// Light in image coordinates: glare blobs drift slowly across frames.
void add_glare(const FrameContext& c, cv::Mat& img, std::vector<float>& gx) {
    const double glare = std::clamp(c.s.glare, 0.0, 1.0);
    if (!(glare > 0)) return;
    const int W = c.W, H = c.H;
    const double dim = std::min(W, H);
    Rng r(hash_of(c.seed, kTagGlare));
    const int K = std::max(1, r.poisson(0.5 + 2.0 * glare));
    Rng rf(hash_of(c.seed, kTagGlareFrame, c.n));
    for (int k = 0; k < K; ++k) {
        const double bx = r.uni(0, W), by = r.uni(0, H);
        const double ax = r.uni(0.05, 0.3) * W, ay = r.uni(0.05, 0.3) * H;
        const double w1 = r.uni(0.003, 0.03), w2 = r.uni(0.003, 0.03), ph1 = r.uni(0, 2 * kPi), ph2 = r.uni(0, 2 * kPi);
        const double sx = r.uni(0.08, 0.3) * dim, sy = r.uni(0.08, 0.3) * dim;
        const double amp = glare * r.uni(50, 220) * (1.0 + 0.1 * rf.gauss());
        const double nd = static_cast<double>(c.n);
        add_blob(img, bx + ax * std::sin(w1 * nd + ph1), by + ay * std::sin(w2 * nd + ph2), sx, sy, amp, gx);
    }
}

// The flame: it sits at the groove at the bottom edge, flickers and
// throws sparks.
void add_flame(const FrameContext& c, cv::Mat& img, std::vector<float>& gx) {
    const double flame = std::clamp(c.s.flame, 0.0, 1.0);
    if (!(flame > 0)) return;
    const int W = c.W, H = c.H;
    const double dim = std::min(W, H);
    Rng r(hash_of(c.seed, kTagFlame, c.n));
    double fx = W / 2.0;
    {
        double x = 0, yy = 0;
        const double Zb = c.rowZ[static_cast<std::size_t>(H - 1)];
        if (c.s.lines_visible && std::isfinite(Zb) &&
            c.cam.plate_to_image(c.path.X(Zb + c.T) + c.s.line_spacing_mm, Zb, x, yy))
            fx = x;
    }
    const double flick = std::clamp(1.0 + 0.15 * r.gauss(), 0.6, 1.4);
    const double fy = H - 1 + 0.05 * H;
    const double sx = (0.04 + 0.07 * flame) * W * flick, sy = (0.06 + 0.2 * flame) * H * flick;
    add_blob(img, fx + r.gauss() * 0.01 * W, fy, sx, sy, flame * r.uni(300, 500) * flick, gx);
    add_blob(img, fx, fy, sx * 0.35, sy * 0.35, flame * 400, gx);
    Rng rsp(hash_of(c.seed, kTagSparks, c.n));
    const int nsparks = rsp.poisson(flame * 30);
    const double scale = dim / 480.0;
    for (int q = 0; q < nsparks; ++q) {
        const double ang = -kPi / 2 + rsp.uni(-1.3, 1.3);
        const double r0 = std::abs(rsp.gauss()) * 1.5;
        const double x0 = fx + r0 * sx * std::cos(ang), y0 = fy + r0 * sy * std::sin(ang);
        const double L = rsp.uni(4, 40) * scale;
        draw_segment(img, x0, y0, x0 + L * std::cos(ang), y0 + L * std::sin(ang), rsp.uni(0.8, 1.8) * std::max(1.0, scale),
                     rsp.uni(120, 255), true);
    }
}

// Visibility: in view, not worn away, and not clipped to white around the truth.
void measure_visibility(const FrameContext& c, const cv::Mat& img, SceneFrame& f) {
    for (int i = 0; i < 2; ++i) {
        int in_view = 0, vis = 0;
        auto& tx = f.truth_x[static_cast<std::size_t>(i)];
        for (int y = 0; y < c.H; ++y) {
            const double x = tx[static_cast<std::size_t>(y)];
            if (!std::isfinite(x)) continue;
            ++in_view;
            if (i == kCalibration && wear_factor(c.s.calibration_wear, c.seed, c.rowZ[static_cast<std::size_t>(y)] + c.T) < 0.35)
                continue;
            const auto* row = img.ptr<float>(y);
            const int xr = static_cast<int>(std::lround(x));
            float mn = std::numeric_limits<float>::infinity();
            for (int xx = std::max(0, xr - 3); xx <= std::min(c.W - 1, xr + 3); ++xx) mn = std::min(mn, row[xx]);
            if (mn >= 254.5f) continue;
            ++vis;
            f.visible_rows[static_cast<std::size_t>(i)][static_cast<std::size_t>(y)] = 1;
        }
        f.visible_fraction[static_cast<std::size_t>(i)] = in_view > 0 ? static_cast<double>(vis) / in_view : 0.0;
    }
}

// The sensor: noise (Irwin-Hall of four 16-bit uniforms: near-gaussian, one
// hash per pixel), then 8 bit.
cv::Mat read_out(const FrameContext& c, const cv::Mat& img) {
    cv::Mat out(c.H, c.W, CV_8UC1);
    const double sigma = std::max(0.0, c.s.noise_sigma);
    const std::uint64_t noise_seed = hash_of(c.seed, kTagNoise, c.n);
    const auto kNorm = static_cast<float>(sigma * std::sqrt(3.0) / 65536.0);
    for (int y = 0; y < c.H; ++y) {
        const auto* src = img.ptr<float>(y);
        auto* dst = out.ptr<std::uint8_t>(y);
        std::uint64_t st = mix64(noise_seed ^ as_key(y));
        for (int x = 0; x < c.W; ++x) {
            float v = src[x];
            if (sigma > 0) {
                st += 0x9E3779B97F4A7C15ull;
                std::uint64_t z = st;
                z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
                z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
                z ^= z >> 31;
                const auto sum = static_cast<float>((z & 0xFFFF) + ((z >> 16) & 0xFFFF) + ((z >> 32) & 0xFFFF) + (z >> 48));
                v += (sum - 131070.0f) * kNorm;
            }
            v = v > 0.0f ? std::min(v, 255.0f) : 0.0f;  // also maps NaN to 0
            // v is in [0, 255] here, so +0.5 and truncation round to nearest (lround would cost, not help).
            dst[x] = static_cast<std::uint8_t>(v + 0.5f);  // NOLINT(bugprone-incorrect-roundings)
        }
    }
    return out;
}

// The layers in order, each on the float radiance image: the plate (texture,
// rust, lines), its sparse marks and grinding, the optics (blur, motion blur),
// the light in image coordinates (glare, flame), exposure; then visibility is
// measured. The sensor's read-out comes after (and after the lens distortion).
cv::Mat render_radiance(const FrameContext& c, SceneFrame& f) {
    const SceneSpec& spec = c.s;
    place_truth(c, f);
    f.truth_model = truth_model(c);

    cv::Mat img(c.H, c.W, CV_32F);
    paint_plate(c, img);
    add_rust(c, img);
    paint_lines(c, img);
    const PlateView view = plate_view(c.cam, c.W, c.H);
    add_plate_marks(c, view, img);
    if (c.W > 1 && c.H > 1)
        add_grinding(img, c.cam, c.rowZ, c.rowS, c.T,
                     grinding_bands(std::clamp(spec.grinding, 0.0, 1.0), c.seed, view, c.T));

    // The optics.
    if (spec.blur_px > 0) gaussian_blur(img, spec.blur_px);
    motion_blur_vertical(img, spec.motion_blur_px);

    std::vector<float> gx;  // scratch row shared by the light blobs
    add_glare(c, img, gx);
    add_flame(c, img, gx);
    apply_exposure(img, c.cam, spec.exposure_gain, spec.vignetting);

    measure_visibility(c, img, f);
    return img;
}

// A distorting lens: the scene is rendered through the ideal pinhole on a
// canvas with a margin large enough for every pixel of the distorted frame,
// then each distorted pixel takes the ideal image where its ray lands
// (bilinear), and the truth per row follows the lines through the lens.
SceneFrame render_distorted(const SceneSpec& spec, std::uint64_t seed, std::uint64_t n) {
    const CameraGeometry& cam = spec.camera;
    const int W = std::clamp(cam.width, 1, 8192), H = std::clamp(cam.height, 1, 8192);
    const auto Wz = static_cast<std::size_t>(W), Hz = static_cast<std::size_t>(H);
    std::vector<float> mapx(Wz * Hz), mapy(Wz * Hz);
    double xmin = 0, xmax = W - 1.0, ymin = 0, ymax = H - 1.0;
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            double xu = x, yu = y;
            undistort_pixel(cam, x, y, xu, yu);
            xmin = std::min(xmin, xu), xmax = std::max(xmax, xu), ymin = std::min(ymin, yu), ymax = std::max(ymax, yu);
            mapx[static_cast<std::size_t>(y) * Wz + static_cast<std::size_t>(x)] = static_cast<float>(xu);
            mapy[static_cast<std::size_t>(y) * Wz + static_cast<std::size_t>(x)] = static_cast<float>(yu);
        }
    const int mx = static_cast<int>(std::ceil(-xmin)) + 3, my = static_cast<int>(std::ceil(-ymin)) + 3;
    SceneSpec ideal = spec;
    ideal.camera.k1 = ideal.camera.k2 = ideal.camera.p1 = ideal.camera.p2 = ideal.camera.k3 = 0.0;
    ideal.camera.cx += mx, ideal.camera.cy += my;
    ideal.camera.width = std::min(8192, mx + static_cast<int>(std::ceil(xmax)) + 4);
    ideal.camera.height = std::min(8192, my + static_cast<int>(std::ceil(ymax)) + 4);
    const FrameContext ci = frame_context(ideal, seed, n);
    SceneFrame fi;
    const cv::Mat big = render_radiance(ci, fi);

    cv::Mat img(H, W, CV_32F);
    for (int y = 0; y < H; ++y) {
        auto* row = img.ptr<float>(y);
        for (int x = 0; x < W; ++x) {
            const std::size_t i = static_cast<std::size_t>(y) * Wz + static_cast<std::size_t>(x);
            const double u = std::clamp(static_cast<double>(mapx[i]) + mx, 0.0, big.cols - 1.001);
            const double v = std::clamp(static_cast<double>(mapy[i]) + my, 0.0, big.rows - 1.001);
            const int u0 = static_cast<int>(u), v0 = static_cast<int>(v);
            const auto fu = static_cast<float>(u - u0), fv = static_cast<float>(v - v0);
            const float* r0 = big.ptr<float>(v0);
            const float* r1 = big.ptr<float>(v0 + 1);
            row[x] = (1 - fv) * ((1 - fu) * r0[u0] + fu * r0[u0 + 1]) + fv * ((1 - fu) * r1[u0] + fu * r1[u0 + 1]);
        }
    }

    const FrameContext c = frame_context(spec, seed, n);
    SceneFrame f;
    f.truth_model = truth_model(c);  // of the undistorted image
    f.travel_mm = fi.travel_mm, f.lateral_mm = fi.lateral_mm, f.heading_deg = fi.heading_deg;
    f.curvature_per_m = fi.curvature_per_m;
    for (std::size_t i = 0; i < 2; ++i) {
        f.truth_x[i].assign(Hz, kNaN);
        f.visible_rows[i].assign(Hz, 0);
        // Walk the ideal truth down its rows, through the lens, and sample each distorted row.
        const auto& tx = fi.truth_x[i];
        double px = kNaN, py = kNaN;
        std::uint8_t pv = 0;
        for (std::size_t yi = 0; yi < tx.size(); ++yi) {
            if (!std::isfinite(tx[yi])) {
                px = py = kNaN;
                continue;
            }
            double xd = 0, yd = 0;
            distort_pixel(cam, tx[yi] - mx, static_cast<double>(yi) - my, xd, yd);
            const std::uint8_t vis = fi.visible_rows[i][yi];
            if (std::isfinite(py) && yd > py) {
                for (int r = static_cast<int>(std::ceil(py)); r <= static_cast<int>(std::floor(yd)); ++r) {
                    if (r < 0 || r >= H) continue;
                    const double t = (r - py) / (yd - py);
                    const double x = px + t * (xd - px);
                    if (x < -0.5 || x > W - 0.5) continue;
                    f.truth_x[i][static_cast<std::size_t>(r)] = x;
                    f.visible_rows[i][static_cast<std::size_t>(r)] = t < 0.5 ? pv : vis;
                }
            }
            px = xd, py = yd, pv = vis;
        }
        int in_view = 0, seen = 0;
        for (std::size_t y = 0; y < Hz; ++y) {
            if (!std::isfinite(f.truth_x[i][y])) continue;
            ++in_view;
            seen += f.visible_rows[i][y];
        }
        f.visible_fraction[i] = in_view > 0 ? static_cast<double>(seen) / in_view : 0.0;
    }
    f.image = read_out(c, img);
    return f;
}

}  // namespace

SceneGenerator::SceneGenerator(const SceneSpec& spec, std::uint64_t seed) : spec_(spec), seed_(seed) {}

SceneFrame SceneGenerator::render(std::uint64_t n) const {
    if (spec_.camera.has_distortion()) return render_distorted(spec_, seed_, n);
    const FrameContext c = frame_context(spec_, seed_, n);
    SceneFrame f;
    const cv::Mat img = render_radiance(c, f);
    f.image = read_out(c, img);
    return f;
}

double washed_out_share(const SceneFrame& f, int line) {
    int rows = 0, clipped = 0;
    for (int y = 0; y < f.image.rows; y += 4) {
        const double x = f.truth_x[static_cast<std::size_t>(line)][static_cast<std::size_t>(y)];
        if (!std::isfinite(x) || x < 0 || x >= f.image.cols) continue;
        const int x0 = std::max(0, static_cast<int>(std::lround(x)) - 4);
        const int x1 = std::min(f.image.cols - 1, static_cast<int>(std::lround(x)) + 4);
        const std::uint8_t* row = f.image.ptr<std::uint8_t>(y);
        int hi = 0;
        for (int c = x0; c <= x1; ++c) hi += row[c] >= 250;
        ++rows;
        clipped += 2 * hi > x1 - x0 + 1;
    }
    return rows > 0 ? static_cast<double>(clipped) / rows : 0.0;
}

}  // namespace seamtrack::vision
