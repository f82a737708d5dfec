#include "vision/internal/particle_tracker.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

#include "vision/internal/map_score.hpp"

namespace seamtrack::vision {

namespace {
double gauss(Rng& rng) {
    // Box-Muller; two uniforms per draw keeps the stream simple and deterministic.
    const double u1 = std::max(1e-12, rng.uniform()), u2 = rng.uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
}
}  // namespace

void LikelihoodMap::build(const EdgeImage& e, const LinePairModel& shape, int full_width, int full_height,
                          float amp_cap, int row_step) {
    scale_ = e.scale();
    const int w = static_cast<int>(std::ceil(full_width * scale_));
    const int h = static_cast<int>(std::ceil(full_height * scale_));
    if (w != w_ || h != h_ || map_.size() != static_cast<size_t>(w) * h) {
        w_ = w;
        h_ = h;
        map_.assign(static_cast<size_t>(w_) * h_, 0.0f);
        dirty_.assign(static_cast<size_t>(h_), {w_, -1});
    } else {
        // Only the bands the last frame wrote are non-zero (edges lie near the prediction).
        for (int y = 0; y < h_; ++y) {
            auto& [lo, hi] = dirty_[static_cast<size_t>(y)];
            if (lo <= hi) std::fill(&map_[static_cast<size_t>(y) * w_ + lo], &map_[static_cast<size_t>(y) * w_ + hi] + 1, 0.0f);
            lo = w_;
            hi = -1;
        }
    }
    // The level rows pair_score reads (1, 1 + row_step, ...) and their full-resolution y.
    const double inv_d = 1.0 / scale_;
    row_l_.clear();
    row_y_.clear();
    for (int yl = 1; yl < h_ - 1; yl += std::max(1, row_step)) {
        row_l_.push_back(yl);
        row_y_.push_back((yl + 0.5) * inv_d - 0.5);
    }
    const float inv = static_cast<float>(1.0 / scale_);
    for (const EdgePixel& p : e.pixels()) {
        const double a = shape.offset_through(p.x, p.y);
        const double s = shape.slope(0, p.y) + shape.eps * (a - shape.a[0]);
        const float wt = edge_weight(p, s, amp_cap);
        if (wt <= 0) continue;
        const int yl = static_cast<int>(std::lround((p.y + 0.5f) / inv - 0.5f));
        const int xl = static_cast<int>(std::lround((p.x + 0.5f) / inv - 0.5f));
        if (yl < 0 || yl >= h_) continue;
        float* row = &map_[static_cast<size_t>(yl) * w_];
        static constexpr float kS[7] = {0.40656966f, 0.67032005f, 0.90483742f, 1.0f,
                                        0.90483742f, 0.67032005f, 0.40656966f};  // S(D) = exp(-D^2/10), eq 12
        for (int d = -3; d <= 3; ++d) {
            const int x = xl + d;
            if (x >= 0 && x < w_) row[x] += wt * kS[d + 3];
        }
        auto& [lo, hi] = dirty_[static_cast<size_t>(yl)];
        lo = std::max(0, std::min(lo, xl - 3));
        hi = std::min(w_ - 1, std::max(hi, xl + 3));
    }
}

std::array<double, 2> LikelihoodMap::pair_score(const LinePairModel& m) const {
    std::array<double, 2> s{0, 0};
    // Every other level row, or fewer: the particles differ by a pixel or two, which a
    // fraction of the full-resolution rows resolves as well as all of them. Both lines in one pass: the
    // bend term k t^2 / (1 + eps t) of LinePairModel::x is the same for both, computed
    // once (the same operations in the same order, so the same sums as one line at a time).
    for (size_t r = 0; r < row_y_.size(); ++r) {
        const double t = row_y_[r] - m.y0;
        const double bend = m.k * t * t / (1.0 + m.eps * t);
        const float* row = &map_[static_cast<size_t>(row_l_[r]) * w_];
        for (int line = 0; line < 2; ++line) {
            const double x = m.a[line] + (m.b + m.eps * (m.a[line] - m.xc)) * t + bend;
            const double xl = (x + 0.5) * scale_ - 0.5;
            const int i = static_cast<int>(std::floor(xl));
            if (i < 0 || i + 1 >= w_) continue;
            const double f = xl - i;
            s[line] += row[i] * (1 - f) + row[i + 1] * f;
        }
    }
    return s;
}

LinePairModel ParticleTracker::to_model(const P& p) const {
    LinePairModel m = mean_;
    m.a = {p.u - 0.5 * p.w, p.u + 0.5 * p.w};  // eq 15
    m.b = p.b;
    m.k = p.k / (h2_ * h2_);
    return m;
}

ParticleTracker::P ParticleTracker::from_model(const LinePairModel& m) const {
    return P{m.k * h2_ * h2_, m.a[1] - m.a[0], 0.5 * (m.a[0] + m.a[1]), m.b};
}

double ParticleTracker::reach(const P& d) const {
    return std::abs(d.u) + 0.5 * std::abs(d.w) + std::abs(d.b) * h2_ + std::abs(d.k);
}

void ParticleTracker::init(const LinePairModel& m, double image_height, Rng& rng, double surprise_px) {
    h2_ = 0.5 * image_height;
    mean_ = predicted_ = m;
    vel_ = P{0, 0, 0, 0};
    surprise_ = P{0, 0, surprise_px, 0};
    const P c = from_model(m);
    p_.resize(opt_.particles);
    for (P& p : p_)
        p = P{c.k + opt_.init_bend_px * gauss(rng), c.w + opt_.init_w_px * gauss(rng), c.u + opt_.init_u_px * gauss(rng),
              c.b + opt_.init_b * gauss(rng)};
    logw_.assign(p_.size(), 0.0);
    w_.assign(p_.size(), 1.0 / p_.size());
}

void ParticleTracker::predict(const CameraGeometry& cam, double travel_mm, Rng& rng) {
    if (p_.empty()) return;
    // Transport the mean model with the plate: image points -> plate, Z - travel -> image,
    // then refit the four parameters (exact for eq 1 paths).
    const double ys[3] = {0.1 * cam.height, 0.5 * cam.height, 0.9 * cam.height};
    Eigen::Matrix<double, 6, 4> A;
    Eigen::Matrix<double, 6, 1> rhs;
    int n = 0;
    for (int line = 0; line < 2; ++line)
        for (double y : ys) {
            double X, Z, x2, y2;
            if (!cam.image_to_plate(mean_.x(line, y), y, X, Z) || !cam.plate_to_image(X, Z - travel_mm, x2, y2)) continue;
            A.row(n) = Eigen::RowVector4d(mean_.design_row(line, y2 - mean_.y0, h2_ * h2_).data());
            rhs(n) = x2;
            ++n;
        }
    if (n == 6) {
        const Eigen::Vector4d q = A.colPivHouseholderQr().solve(rhs);
        if (q.allFinite()) {
            LinePairModel moved = mean_;
            moved.a = {q(0), q(1)};
            moved.b = q(2) + mean_.eps * mean_.xc;
            moved.k = q(3) / (h2_ * h2_);
            recentre(moved);
        }
    }
    // Constant velocity: what the travel does not explain, the path did on the last frames.
    P c = from_model(mean_);
    c.k += vel_.k; c.w += vel_.w; c.u += vel_.u; c.b += vel_.b;
    recentre(to_model(c));
    predicted_ = mean_;
    // Diffusion: the steady track's, widened by how wrong the recent predictions were.
    const double g = opt_.diffusion_gain;
    const double su = opt_.diff_u_px + g * surprise_.u, sw = opt_.diff_w_px + g * surprise_.w;
    const double sb = opt_.diff_b + g * surprise_.b, sk = opt_.diff_bend_px + g * surprise_.k;
    for (P& p : p_) {
        p.u += su * gauss(rng);
        p.w += sw * gauss(rng);
        p.b += sb * gauss(rng);
        p.k += sk * gauss(rng);
    }
    // Spread of the predicted cloud (before this frame's evidence narrows it).
    double mu = 0, mw = 0, vu = 0, vw = 0;
    for (size_t i = 0; i < p_.size(); ++i) { mu += w_[i] * p_[i].u; mw += w_[i] * p_[i].w; }
    for (size_t i = 0; i < p_.size(); ++i) {
        vu += w_[i] * (p_[i].u - mu) * (p_[i].u - mu);
        vw += w_[i] * (p_[i].w - mw) * (p_[i].w - mw);
    }
    pred_spread_ = std::sqrt(std::max(vu, vw));
}

TrackEstimate ParticleTracker::update(const LikelihoodMap& map, double mu_px, double sigma_px, Rng& rng) {
    TrackEstimate est;
    if (p_.empty()) return est;
    const size_t n = p_.size();
    double mx = -INFINITY, best_ll = -INFINITY;
    for (size_t i = 0; i < n; ++i) {
        const LinePairModel m = to_model(p_[i]);
        // Same MAP score as the detector: log-likelihood of both lines plus the spacing prior.
        const std::array<double, 2> score = map.pair_score(m);
        const double ll = std::log1p(score[0]) + std::log1p(score[1]);
        best_ll = std::max(best_ll, ll);
        logw_[i] = (ll + spacing_log_prior(m.a[0], m.a[1], mu_px, sigma_px)) / opt_.temperature;
        mx = std::max(mx, logw_[i]);
    }
    est.best_log_lik = best_ll;
    // Sequential importance weights: previous weight times this frame's likelihood.
    double sw = 0;
    for (size_t i = 0; i < n; ++i) sw += (w_[i] = w_[i] * std::exp(logw_[i] - mx));
    if (!(sw > 0)) {
        std::fill(w_.begin(), w_.end(), 1.0);
        sw = static_cast<double>(n);
    }
    double s2 = 0;
    P mean{0, 0, 0, 0};
    for (size_t i = 0; i < n; ++i) {
        w_[i] /= sw;  // normalisation
        s2 += w_[i] * w_[i];
        mean.k += w_[i] * p_[i].k; mean.w += w_[i] * p_[i].w; mean.u += w_[i] * p_[i].u; mean.b += w_[i] * p_[i].b;
    }
    double vu = 0, vw = 0;
    for (size_t i = 0; i < n; ++i) {
        vu += w_[i] * (p_[i].u - mean.u) * (p_[i].u - mean.u);
        vw += w_[i] * (p_[i].w - mean.w) * (p_[i].w - mean.w);
    }
    mean_ = to_model(mean);
    est.model = mean_;
    est.sd_u_px = std::sqrt(vu);
    est.sd_w_px = std::sqrt(vw);
    est.ess_share = 1.0 / (s2 * static_cast<double>(n));
    if (est.ess_share < opt_.resample_ess) {
        // Systematic resampling.
        tmp_.resize(n);
        const double step = 1.0 / static_cast<double>(n);
        double u = rng.uniform() * step, c = w_[0];
        size_t j = 0;
        for (size_t i = 0; i < n; ++i) {
            while (u > c && j + 1 < n) c += w_[++j];
            tmp_[i] = p_[j];
            u += step;
        }
        p_.swap(tmp_);
        std::fill(w_.begin(), w_.end(), step);
    }
    return est;
}

void ParticleTracker::observe(const LinePairModel& m) {
    if (p_.empty()) return;
    const P z = from_model(m), pr = from_model(predicted_);
    const P r{z.k - pr.k, z.w - pr.w, z.u - pr.u, z.b - pr.b};  // innovation
    const double s = opt_.surprise_smoothing;
    // The spacing moves by at most max_spacing_rate a frame: a measurement that changed it by
    // several times that is on another edge of a line's structure, not motion, and teaches no
    // velocity at all (half its jump would otherwise move the centre on, too).
    const double w_rate = opt_.max_spacing_rate * std::abs(z.w);
    const double g = std::abs(r.w) > 3.0 * w_rate ? 0.0 : opt_.velocity_gain;
    vel_ = P{vel_.k + g * r.k, vel_.w + g * r.w, vel_.u + g * r.u, vel_.b + g * r.b};
    vel_.w = std::clamp(vel_.w, -w_rate, w_rate);
    surprise_ = P{(1 - s) * surprise_.k + s * std::abs(r.k), (1 - s) * surprise_.w + s * std::abs(r.w),
                  (1 - s) * surprise_.u + s * std::abs(r.u), (1 - s) * surprise_.b + s * std::abs(r.b)};
    recentre(m);
}

void ParticleTracker::coast(const LinePairModel& m, int sure_line) {
    const double d = opt_.velocity_decay;
    const double u = vel_.u;
    vel_ = P{d * vel_.k, d * vel_.w, d * vel_.u, d * vel_.b};
    if ((sure_line == 0 || sure_line == 1) && opt_.partial_velocity_gain > 0) {
        const auto i = static_cast<std::size_t>(sure_line);
        const double r = m.a[i] - predicted_.a[i];
        const double s = opt_.surprise_smoothing;
        vel_.u = u + opt_.partial_velocity_gain * r;
        surprise_.u = (1 - s) * surprise_.u + s * std::abs(r);
    }
    recentre(m);
}

void ParticleTracker::recentre(const LinePairModel& m) {
    const P to = from_model(m), from = from_model(mean_);
    for (P& p : p_) {
        p.k += to.k - from.k;
        p.w += to.w - from.w;
        p.u += to.u - from.u;
        p.b += to.b - from.b;
    }
    mean_ = m;
}

namespace {
void put_model(std::vector<double>& v, const LinePairModel& m) {
    const auto f = m.flat();
    v.insert(v.end(), f.begin(), f.end());
}
constexpr std::size_t kModelDoubles = LinePairModel::kFlatSize;
}  // namespace

// Layout: n, then n particles (k, w, u, b), n log weights, n weights; mean, prediction
// (7 each), velocity, surprise (4 each), h2, predicted spread.
std::vector<double> ParticleTracker::save() const {
    std::vector<double> v;
    const std::size_t n = p_.size();
    v.reserve(1 + 6 * n + 2 * kModelDoubles + 10);
    v.push_back(static_cast<double>(n));
    for (const P& p : p_) v.insert(v.end(), {p.k, p.w, p.u, p.b});
    const bool weighted = logw_.size() == n && w_.size() == n;
    for (std::size_t i = 0; i < n; ++i) v.push_back(weighted ? logw_[i] : 0.0);
    for (std::size_t i = 0; i < n; ++i) v.push_back(weighted ? w_[i] : 0.0);
    put_model(v, mean_);
    put_model(v, predicted_);
    v.insert(v.end(), {vel_.k, vel_.w, vel_.u, vel_.b, surprise_.k, surprise_.w, surprise_.u, surprise_.b, h2_,
                       pred_spread_});
    return v;
}

bool ParticleTracker::restore(const std::vector<double>& v) {
    if (v.empty() || !(v[0] >= 0) || v[0] > 1e6 || v[0] != std::floor(v[0])) return false;
    const auto n = static_cast<std::size_t>(v[0]);
    if (v.size() != 1 + 6 * n + 2 * kModelDoubles + 10) return false;
    const double* d = v.data() + 1;
    p_.resize(n);
    for (std::size_t i = 0; i < n; ++i, d += 4) p_[i] = P{d[0], d[1], d[2], d[3]};
    logw_.assign(d, d + n);
    d += n;
    w_.assign(d, d + n);
    d += n;
    mean_ = LinePairModel::from_flat(d);
    d += kModelDoubles;
    predicted_ = LinePairModel::from_flat(d);
    d += kModelDoubles;
    vel_ = P{d[0], d[1], d[2], d[3]};
    surprise_ = P{d[4], d[5], d[6], d[7]};
    h2_ = d[8];
    pred_spread_ = d[9];
    tmp_.clear();
    return true;
}

}  // namespace seamtrack::vision
