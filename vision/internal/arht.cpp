#include "vision/internal/arht.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace seamtrack::vision {

namespace {


constexpr int kGridCells = 128;  // vote grid is kGridCells x kGridCells cells of the circle radius

// Densest 2x2 block of vote-grid cells so far: it approximates the densest circle of radius `cell`.
struct DensestBlock {
    int cu = -1, cv = -1;
    std::uint32_t count = 0;
};

// (u, v) of the vote of the pair (p, q), or false when the pair is rejected: the gradient
// directions differ, the pair fails the same-line check, or the solution is out of range.
bool pair_vote(const LinePairModel& base, const EdgePixel& p, double s1, const EdgePixel& q, double h2,
               const ArhtOptions& opt, float& u, float& v) {
    double dd = std::abs(std::atan2(p.gy, p.gx) - std::atan2(q.gy, q.gx));
    dd = std::fmod(dd, std::numbers::pi);
    dd = std::min(dd, std::numbers::pi - dd);
    if (dd > opt.max_dir_diff_rad) return false;
    if (q.gx == 0) return false;
    const double s2 = -q.gy / q.gx;
    // Same-line check: for a parabola-like arc the chord slope equals the mean of the
    // end tangents. Pairs failing it (one pixel on a scratch, one on a line) only add noise.
    const double chord = (q.x - p.x) / (q.y - p.y);
    if (std::abs(chord - 0.5 * (s1 + s2)) > opt.max_chord_mismatch) return false;
    double b, k;
    if (!arht_pair_solution(base, p.x, p.y, s1, q.x, q.y, s2, b, k)) return false;
    if (std::abs(b) > opt.max_abs_slope) return false;
    u = static_cast<float>(b * h2);
    v = static_cast<float>(k * h2 * h2);
    return !(std::abs(v) > opt.max_bend_px);
}

// Counts the vote in its grid cell (votes outside the grid are not counted) and updates `best`.
void add_to_grid(std::vector<std::uint32_t>& grid, float u, float v, double cell, DensestBlock& best) {
    constexpr int ncell = kGridCells;
    const int cu = static_cast<int>(std::floor(u / cell)) + ncell / 2;
    const int cv = static_cast<int>(std::floor(v / cell)) + ncell / 2;
    if (cu < 0 || cu >= ncell || cv < 0 || cv >= ncell) return;
    ++grid[static_cast<size_t>(cv) * ncell + cu];
    // Only the four blocks holding this cell can have changed.
    for (int bv = std::max(0, cv - 1); bv <= std::min(ncell - 2, cv); ++bv)
        for (int bu = std::max(0, cu - 1); bu <= std::min(ncell - 2, cu); ++bu) {
            const std::uint32_t s = grid[bv * ncell + bu] + grid[bv * ncell + bu + 1] +
                                    grid[(bv + 1) * ncell + bu] + grid[(bv + 1) * ncell + bu + 1];
            if (s > best.count) { best.count = s; best.cu = bu; best.cv = bv; }
        }
}
}  // namespace

bool arht_pair_solution(const LinePairModel& m, double x1, double y1, double s1, double x2, double y2, double s2,
                        double& b, double& k) {
    const double t1 = y1 - m.y0, t2 = y2 - m.y0;
    const double d1 = 1.0 + m.eps * t1, d2 = 1.0 + m.eps * t2;
    if (d1 <= 0 || d2 <= 0) return false;
    const double w1 = t1 / d1, w2 = t2 / d2;
    if (std::abs(w1 - w2) < 1e-6) return false;
    const double G1 = m.eps * x1 - s1 * d1;
    const double G2 = m.eps * x2 - s2 * d2;
    k = -(G1 - G2) / (2.0 * (w1 - w2));
    b = m.eps * m.xc - G1 - 2.0 * k * w1;
    return std::isfinite(b) && std::isfinite(k);
}

void Arht::index_edges(const std::vector<EdgePixel>& edges) {
    // Gradient-weighted sampling: cumulative amplitude over all pixels.
    cdf_.resize(edges.size());
    double acc = 0;
    for (std::uint32_t i = 0; i < edges.size(); ++i) {
        acc += edges[i].amp;
        cdf_[i] = acc;
    }

    // Rows of the level that hold edge pixels (pixels() is row-major, sorted by x in a row).
    row_y_.clear();
    row_start_.clear();
    pixel_row_.resize(edges.size());
    for (std::uint32_t i = 0; i < edges.size(); ++i) {
        if (i == 0 || edges[i].y != edges[i - 1].y) { row_y_.push_back(edges[i].y); row_start_.push_back(i); }
        pixel_row_[i] = static_cast<std::uint32_t>(row_y_.size() - 1);
    }
    row_start_.push_back(static_cast<std::uint32_t>(edges.size()));
    index_cdf();
}

void Arht::index_cdf() {
    // Guide table: thr_[b] = b * (total / G) for b in [0, G), guide_[b] = the first index
    // whose cdf exceeds thr_[b] (a merge pass), guide_[G] = n.
    const size_t n = cdf_.size();
    const double total = n ? cdf_.back() : 0.0;
    const size_t G = std::max<size_t>(16, n / 2);
    guide_.resize(G + 1);
    thr_.resize(G);
    guide_scale_ = total > 0 ? static_cast<double>(G) / total : 0.0;
    const double step = total / static_cast<double>(G);
    size_t j = 0;
    for (size_t b = 0; b < G; ++b) {
        thr_[b] = static_cast<double>(b) * step;
        while (j < n && cdf_[j] <= thr_[b]) ++j;
        guide_[b] = static_cast<std::uint32_t>(j);
    }
    guide_[G] = static_cast<std::uint32_t>(n);
}

std::uint32_t Arht::sample_cdf(Rng& rng) const {
    const double r = rng.uniform() * cdf_.back();
    // std::upper_bound(cdf_, r), found from the guide table: with thr_[b] <= r < thr_[b + 1]
    // (or b the last bucket), the first cdf above r lies in [guide_[b], guide_[b + 1]], and
    // it is guide_[b] plus the count of that range's values <= r (cdf_ is non-decreasing).
    size_t idx = 0;
    if (guide_scale_ > 0 && r >= 0) {
        const size_t G = thr_.size();
        size_t b = static_cast<size_t>(std::min(r * guide_scale_, static_cast<double>(G - 1)));
        while (b > 0 && thr_[b] > r) --b;
        while (b + 1 < G && thr_[b + 1] <= r) ++b;
        idx = guide_[b];
        for (std::uint32_t e = guide_[b + 1], i = guide_[b]; i < e; ++i) idx += cdf_[i] <= r ? 1 : 0;
    } else {
        idx = static_cast<size_t>(std::upper_bound(cdf_.begin(), cdf_.end(), r) - cdf_.begin());
    }
    return static_cast<std::uint32_t>(std::min(idx, cdf_.size() - 1));
}

const EdgePixel* Arht::find_partner(const std::vector<EdgePixel>& edges, const EdgePixel& p, double s1,
                                    double pix, Rng& rng, const ArhtOptions& opt) const {
    const int nrows = static_cast<int>(row_y_.size());
    // Rows at least min_dy away: sample in the union of the two allowed bands (their
    // bounds per row of p, from run()).
    const std::uint32_t pr = pixel_row_[static_cast<size_t>(&p - edges.data())];
    const std::ptrdiff_t split = band_lo_[pr], split2 = band_hi_[pr];
    const std::uint32_t n_lo = static_cast<std::uint32_t>(split), n_hi = static_cast<std::uint32_t>(nrows - split2);
    if (n_lo + n_hi == 0) return nullptr;
    const std::uint32_t pick = rng.below(n_lo + n_hi);
    const int r2 = pick < n_lo ? static_cast<int>(pick) : static_cast<int>(split2 + (pick - n_lo));
    const double dyp = row_y_[r2] - p.y;
    const double xp = p.x + s1 * dyp, tol = opt.tangent_tolerance * std::abs(dyp) + 2.0 * pix;
    const EdgePixel* rb = edges.data() + row_start_[r2];
    const EdgePixel* re = edges.data() + row_start_[r2 + 1];
    const EdgePixel* lo = std::lower_bound(rb, re, xp - tol, [](const EdgePixel& e, double v) { return e.x < v; });
    // In that window, the pixel whose gradient direction best matches p's.
    const EdgePixel* qb = nullptr;
    double best_cos = -1;
    const double pn = 1.0 / (p.amp + 1e-9);
    for (const EdgePixel* it = lo; it != re && it->x <= xp + tol; ++it) {
        const double c = std::abs(p.gx * it->gx + p.gy * it->gy) * pn / (it->amp + 1e-9);
        if (c > best_cos) { best_cos = c; qb = it; }
    }
    return qb;
}

int Arht::mean_shift(double cell, double& cu, double& cv) const {
    int inside = 0;
    for (int it = 0; it < 4; ++it) {
        double su = 0, sv = 0;
        inside = 0;
        for (const Vote& vt : votes_) {
            const double du = vt.u - cu, dv = vt.v - cv;
            if (du * du + dv * dv <= cell * cell) { su += vt.u; sv += vt.v; ++inside; }
        }
        if (inside == 0) break;
        cu = su / inside;
        cv = sv / inside;
    }
    return inside;
}

ArhtResult Arht::run(const std::vector<EdgePixel>& edges, const LinePairModel& base, double image_height,
                     int level_rows, Rng& rng, const ArhtOptions& opt) {
    ArhtResult res;
    if (edges.size() < 8) return res;
    const double h2 = image_height * 0.5;
    index_edges(edges);
    const double pix = image_height / std::max(1.0, static_cast<double>(level_rows));
    votes_.clear();
    const double min_dy = opt.min_dy_frac * image_height;
    // find_partner's two bounds of the rows at least min_dy away, once per row of the
    // level instead of twice per pair (they depend on the row's y only).
    band_lo_.resize(row_y_.size());
    band_hi_.resize(row_y_.size());
    for (size_t r = 0; r < row_y_.size(); ++r) {
        const float y = row_y_[r];
        band_lo_[r] = static_cast<std::uint32_t>(
            std::lower_bound(row_y_.begin(), row_y_.end(), static_cast<float>(y - min_dy)) - row_y_.begin());
        band_hi_[r] = static_cast<std::uint32_t>(
            std::lower_bound(row_y_.begin(), row_y_.end(), static_cast<float>(y + min_dy)) - row_y_.begin());
    }
    const double cell = opt.radius_px;  // grid cell = circle radius
    grid_.assign(static_cast<size_t>(kGridCells) * kGridCells, 0);

    DensestBlock best;
    int prev_best = -1, stable = 0;
    while (res.pairs_sampled < opt.max_pairs) {
        for (int n = 0; n < opt.batch; ++n) {
            ++res.pairs_sampled;
            const EdgePixel& p = edges[sample_cdf(rng)];
            if (p.gx == 0) continue;
            // Adaptive pairing: the partner is drawn from a row far enough away, near where
            // p's own tangent says the same line passes (most pairs then share a line).
            const double s1 = -p.gy / p.gx;
            const EdgePixel* q = find_partner(edges, p, s1, pix, rng, opt);
            float u, v;
            if (!q || !pair_vote(base, p, s1, *q, h2, opt, u, v)) continue;
            votes_.push_back({u, v});
            add_to_grid(grid_, u, v, cell, best);
        }
        const int key = best.cv * kGridCells + best.cu;
        stable = (key == prev_best) ? stable + 1 : 0;
        prev_best = key;
        // Adaptive stop: a clear, stable winner.
        if (best.count >= static_cast<std::uint32_t>(opt.min_votes) &&
            best.count >= opt.min_share * static_cast<double>(votes_.size()) && stable >= 1)
            break;
    }
    res.votes_total = static_cast<int>(votes_.size());
    if (best.count < 6) return res;

    // Mean shift inside the circle from the block centre.
    const int centre = kGridCells / 2;  // the cell of (u, v) = (0, 0)
    double cu = (best.cu - centre + 1) * cell, cv = (best.cv - centre + 1) * cell;
    const int inside = mean_shift(cell, cu, cv);
    if (inside < 6) return res;
    res.ok = true;
    res.b = cu / h2;
    res.k = cv / (h2 * h2);
    res.votes_in_circle = inside;
    return res;
}

}  // namespace seamtrack::vision
