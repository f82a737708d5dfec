#include "bench/hough_baseline.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <vector>

#include <Eigen/Dense>
#include <opencv2/imgproc.hpp>

namespace seamtrack::vision {
namespace {

struct Seg {
    double x0, y0, x1, y1;
    double xm;   // x where the (extended) segment crosses the reference row
    double len;
};

struct Cluster {
    std::vector<int> segs;
    double xm = 0;  // length-weighted
    double len = 0;
};

struct Point {
    int line;
    double t, x;
};

// Least squares for the model written linearly in (a0, a1, b, k):
//   x + eps xc t = a_i (1 + eps t) + b t + k t^2 / (1 + eps t).
bool fit(const std::vector<Point>& pts, LinePairModel& m, bool with_k) {
    const int nu = with_k ? 4 : 3;
    if (static_cast<int>(pts.size()) < nu + 1) return false;
    Eigen::MatrixXd A = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(pts.size()), nu);
    Eigen::VectorXd r(static_cast<Eigen::Index>(pts.size()));
    for (std::size_t n = 0; n < pts.size(); ++n) {
        const auto row = static_cast<Eigen::Index>(n);
        const double d = 1.0 + m.eps * pts[n].t;
        A(row, pts[n].line) = d;
        A(row, 2) = pts[n].t;
        if (with_k) A(row, 3) = pts[n].t * pts[n].t / d;
        r(row) = pts[n].x + m.eps * m.xc * pts[n].t;
    }
    const auto qr = A.colPivHouseholderQr();
    if (qr.rank() < nu) return false;
    const Eigen::VectorXd s = qr.solve(r);
    m.a = {s(0), s(1)};
    m.b = s(2);
    m.k = with_k ? s(3) : 0.0;
    return std::isfinite(m.a[0]) && std::isfinite(m.a[1]) && std::isfinite(m.b) && std::isfinite(m.k);
}

// Hough segments within ~25 deg of vertical (the lines run roughly along the image
// columns), sorted by where they cross the reference row y0.
std::vector<Seg> near_vertical_segments(const cv::Mat& gray, const HoughOptions& opt, double y0) {
    const int H = gray.rows;
    cv::Mat blurred, edges;
    cv::GaussianBlur(gray, blurred, cv::Size(5, 5), 1.2);
    cv::Canny(blurred, edges, opt.canny_low, opt.canny_high, 3, true);
    std::vector<cv::Vec4i> raw;
    cv::HoughLinesP(edges, raw, 1.0, std::numbers::pi / 180.0, std::max(15, H / 16), std::max(10.0, H / 10.0),
                    std::max(3.0, H / 60.0));

    std::vector<Seg> segs;
    for (const auto& v : raw) {
        const double dx = v[2] - v[0], dy = v[3] - v[1];
        if (std::abs(dy) < 1 || std::abs(dx) > 0.45 * std::abs(dy)) continue;
        Seg s{double(v[0]), double(v[1]), double(v[2]), double(v[3]), 0, std::hypot(dx, dy)};
        s.xm = s.x0 + (y0 - s.y0) * dx / dy;
        segs.push_back(s);
    }
    std::sort(segs.begin(), segs.end(), [](const Seg& a, const Seg& b) { return a.xm < b.xm; });
    return segs;
}

// Segments (sorted by xm) grouped where consecutive ones cross the reference row within `tol`.
std::vector<Cluster> cluster_segments(const std::vector<Seg>& segs, double tol) {
    std::vector<Cluster> cl;
    for (int i = 0; i < static_cast<int>(segs.size()); ++i) {
        const Seg& s = segs[static_cast<std::size_t>(i)];
        if (cl.empty() || s.xm - segs[static_cast<std::size_t>(cl.back().segs.back())].xm > tol) cl.emplace_back();
        Cluster& c = cl.back();
        c.segs.push_back(i);
        c.xm = (c.xm * c.len + s.xm * s.len) / (c.len + s.len);
        c.len += s.len;
    }
    return cl;
}

// Pair with the spacing prior: well supported on both sides, spacing near spacing_px (sigma
// sig). False when no pair is within 3 sigma.
bool pick_pair(const std::vector<Cluster>& cl, double spacing_px, double sig, int& bi, int& bj) {
    bi = -1, bj = -1;
    double best = 0;
    for (std::size_t i = 0; i < cl.size(); ++i)
        for (std::size_t j = i + 1; j < cl.size(); ++j) {
            const double r = (cl[j].xm - cl[i].xm - spacing_px) / sig;
            if (std::abs(r) > 3) continue;
            const double score = std::sqrt(cl[i].len * cl[j].len) * std::exp(-0.5 * r * r);
            if (score > best) best = score, bi = static_cast<int>(i), bj = static_cast<int>(j);
        }
    return bi >= 0;
}

// Both ends and the middle of each segment of the two clusters, as fit points (t = y - y0);
// t_span: the rows they cover.
std::vector<Point> pair_points(const std::vector<Seg>& segs, const Cluster& c0, const Cluster& c1, double y0,
                               double& t_span) {
    std::vector<Point> pts;
    double tmin = 1e300, tmax = -1e300;
    for (int line = 0; line < 2; ++line)
        for (int si : (line == 0 ? c0 : c1).segs) {
            const Seg& s = segs[static_cast<std::size_t>(si)];
            for (double u : {0.0, 0.5, 1.0}) {
                const double y = s.y0 + u * (s.y1 - s.y0);
                pts.push_back({line, y - y0, s.x0 + u * (s.x1 - s.x0)});
                tmin = std::min(tmin, y - y0), tmax = std::max(tmax, y - y0);
            }
        }
    t_span = tmax - tmin;
    return pts;
}

// fit(), then one round of outlier rejection (stray segments merged into a cluster).
bool fit_robust(const std::vector<Point>& pts, LinePairModel& m, bool with_k, double y0) {
    if (!fit(pts, m, with_k)) return false;
    std::vector<double> res;
    res.reserve(pts.size());
    for (const auto& p : pts) res.push_back(std::abs(m.x(p.line, p.t + y0) - p.x));
    std::vector<double> sorted = res;
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<long>(sorted.size() / 2), sorted.end());
    const double cut = 2.0 + 3.0 * sorted[sorted.size() / 2];
    std::vector<Point> kept;
    for (std::size_t n = 0; n < pts.size(); ++n)
        if (res[n] <= cut) kept.push_back(pts[n]);
    LinePairModel m2 = m;
    if (kept.size() < pts.size() && fit(kept, m2, with_k)) m = m2;
    return true;
}

// Millimetre outputs at the torch row, through the camera geometry.
void set_plate_outputs(const CameraGeometry& g, const LinePairModel& m, int H, Measurement& out) {
    const double yt = out.torch_row;
    std::array<double, 2> X{}, Z{};
    for (int i = 0; i < 2; ++i) g.image_to_plate(m.x(i, yt), yt, X[static_cast<std::size_t>(i)], Z[static_cast<std::size_t>(i)]);
    out.offset_mm = X;
    out.spacing_mm = X[1] - X[0];
    // Heading and curvature of the groove from three plate points up the image (quadratic X(Z)).
    std::array<double, 3> zs{}, xs{};
    for (int q = 0; q < 3; ++q) {
        const double y = yt - q * (H / 4.0);
        g.image_to_plate(m.x(kGroove, y), y, xs[static_cast<std::size_t>(q)], zs[static_cast<std::size_t>(q)]);
    }
    const double d01 = (xs[1] - xs[0]) / (zs[1] - zs[0]), d12 = (xs[2] - xs[1]) / (zs[2] - zs[1]);
    const double x2 = 2.0 * (d12 - d01) / (zs[2] - zs[0]);
    const double x1 = d01 + 0.5 * x2 * (zs[0] - zs[1]);  // derivative at zs[0]
    if (std::isfinite(x1) && std::isfinite(x2)) {
        out.heading_deg = std::atan(x1) * 180.0 / std::numbers::pi;
        out.curvature_per_m = 1000.0 * x2 / std::pow(1.0 + x1 * x1, 1.5);
    }
}

}  // namespace

HoughBaseline::HoughBaseline(const DetectorConfig& cfg, const HoughOptions& opt) : cfg_(cfg), opt_(opt) {}

Measurement HoughBaseline::detect(const cv::Mat& gray, std::uint64_t frame_id) const {
    Measurement out;
    out.frame_id = frame_id;
    out.mode = EngineMode::kDetecting;
    if (gray.empty() || gray.type() != CV_8UC1) return out;
    const int H = gray.rows;
    const double y0 = H / 2.0;
    out.model = LinePairModel::for_geometry(cfg_.camera, y0);
    out.torch_row = cfg_.torch_row < 0 ? H - 1.0 : cfg_.torch_row;

    const std::vector<Seg> segs = near_vertical_segments(gray, opt_, y0);
    if (segs.size() < 2) return out;
    // Both edges of a thin line (and the pieces of a broken one) land within a few px at the middle row.
    const double spacing_px = cfg_.line_spacing_mm / cfg_.camera.mm_per_px(y0);
    const double tol = std::max(3.0, 0.03 * spacing_px);
    const std::vector<Cluster> cl = cluster_segments(segs, tol);
    const double sig = std::max(1.0, cfg_.spacing_sigma_rel * spacing_px);
    int bi, bj;
    if (!pick_pair(cl, spacing_px, sig, bi, bj)) return out;

    double t_span;
    const std::vector<Point> pts =
        pair_points(segs, cl[static_cast<std::size_t>(bi)], cl[static_cast<std::size_t>(bj)], y0, t_span);
    // A bend term only when the evidence spans enough of the image to tell it from noise.
    const bool with_k = t_span > 0.5 * H;
    LinePairModel m = out.model;
    if (!fit_robust(pts, m, with_k, y0)) return out;

    out.model = m;
    out.found = true;
    out.confidence = {0.9, 0.9};  // the baseline has no calibrated confidence: found or not
    set_plate_outputs(cfg_.camera, m, H, out);
    return out;
}

}  // namespace seamtrack::vision
