#include "vision/internal/map_score.hpp"

#include <algorithm>
#include <cmath>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace seamtrack::vision {

namespace {
// S(D) = exp(-D^2/10) from a table (1/64 px steps up to |D| = 8): the profile's inner loop.
struct SofD {
    float t[8 * 64 + 2];
    // t[i] and t[i + 1] as doubles (exact), side by side: one load per bin in add_span.
    alignas(16) double t2[8 * 64 + 1][2];
    SofD() {
        for (int i = 0; i < 8 * 64 + 2; ++i) t[i] = static_cast<float>(std::exp(-(i / 64.0) * (i / 64.0) / 10.0));
        for (int i = 0; i < 8 * 64 + 1; ++i) { t2[i][0] = t[i]; t2[i][1] = t[i + 1]; }
    }
};
const SofD kSofD;
inline double s_of_d(double D) {
    const double a = std::min(std::abs(D) * 64.0, 8.0 * 64.0);
    const int i = static_cast<int>(a);
    const double f = a - i;
    return kSofD.t[i] * (1 - f) + kSofD.t[i + 1] * f;
}
#if defined(__SSE2__)
// v[j] += w * s_of_d(j - fb) for j in [j0, j1] with |j - fb| <= R_level, two bins at a
// time: each lane does s_of_d's operations in its order (|D| by clearing the sign bit,
// min, truncation, the two table values as doubles), so each sum is the same double.
// A bin beyond R_level gets + 0.0, which leaves it as it is (bins are never -0.0).
inline void add_span(double* v, int j0, int j1, double fb, double w, double R_level) {
    const __m128d vfb = _mm_set1_pd(fb), vw = _mm_set1_pd(w), vR = _mm_set1_pd(R_level);
    const __m128d k64 = _mm_set1_pd(64.0), kmax = _mm_set1_pd(8.0 * 64.0), one = _mm_set1_pd(1.0);
    const __m128d sign = _mm_set1_pd(-0.0);
    int j = j0;
    __m128d jv = _mm_set_pd(j0 + 1, j0);  // (j, j + 1), exact integers
    for (; j + 1 <= j1; j += 2, jv = _mm_add_pd(jv, _mm_set1_pd(2.0))) {
        const __m128d D = _mm_sub_pd(jv, vfb);
        const __m128d ad = _mm_andnot_pd(sign, D);
        const __m128d keep = _mm_cmple_pd(ad, vR);
        const __m128d A = _mm_min_pd(_mm_mul_pd(ad, k64), kmax);
        const __m128i I = _mm_cvttpd_epi32(A);
        const __m128d f = _mm_sub_pd(A, _mm_cvtepi32_pd(I));
        const int i0 = _mm_cvtsi128_si32(I), i1 = _mm_cvtsi128_si32(_mm_shuffle_epi32(I, 1));
        const __m128d p0 = _mm_load_pd(kSofD.t2[i0]), p1 = _mm_load_pd(kSofD.t2[i1]);
        const __m128d t0 = _mm_unpacklo_pd(p0, p1);  // (t[i0], t[i1])
        const __m128d t1 = _mm_unpackhi_pd(p0, p1);  // (t[i0 + 1], t[i1 + 1])
        const __m128d sd = _mm_add_pd(_mm_mul_pd(t0, _mm_sub_pd(one, f)), _mm_mul_pd(t1, f));
        const __m128d add = _mm_and_pd(keep, _mm_mul_pd(vw, sd));
        _mm_storeu_pd(v + j, _mm_add_pd(_mm_loadu_pd(v + j), add));
    }
    if (j == j1) {
        const double D = j - fb;
        if (!(std::abs(D) > R_level)) v[j] += w * s_of_d(D);
    }
}
#endif
// static_cast<int>(std::lround(x)) without the library call: x - trunc(x) is exact (the
// fractional part), so the half-away-from-zero test on it is lround's own.
inline int round_half_away(double x) {
    if (!(std::abs(x) < 1e9)) return static_cast<int>(std::lround(x));
    const int t = static_cast<int>(x);
    const double r = x - static_cast<double>(t);
    return t + (r >= 0.5 ? 1 : 0) - (r <= -0.5 ? 1 : 0);
}
}  // namespace

void OffsetProfile::reset(const EdgeImage& edges, double a_min, double a_max) {
    bin_ = 1.0 / edges.scale();
    int e = 0;
    inv_exact_ = std::frexp(bin_, &e) == 0.5;  // a power of two: 1/bin is exact
    inv_bin_ = 1.0 / bin_;
    a_min_ = a_min;
    const int n = std::max(1, static_cast<int>(std::ceil((a_max - a_min) / bin_)) + 1);
    v_.assign(static_cast<size_t>(n), 0.0);
}

#if defined(__SSE2__)
// reaches() of two offsets, as bits 0 and 1. With c = round_half_away(fb), c + R >= 0 is
// fb > -R - 0.5 and c - R < n is fb < n + R - 0.5 (round half away from zero: -R - 0.5
// rounds to -R - 1, n + R - 0.5 to n + R); both bounds are exact doubles.
inline int OffsetProfile::reach_mask(__m128d a, int R) const {
    const __m128d d = _mm_sub_pd(a, _mm_set1_pd(a_min_));
    const __m128d fb = inv_exact_ ? _mm_mul_pd(d, _mm_set1_pd(inv_bin_)) : _mm_div_pd(d, _mm_set1_pd(bin_));
    const __m128d lo = _mm_set1_pd(-R - 0.5), hi = _mm_set1_pd(static_cast<double>(v_.size()) + R - 0.5);
    return _mm_movemask_pd(_mm_and_pd(_mm_cmpgt_pd(fb, lo), _mm_cmplt_pd(fb, hi)));
}
#endif

inline bool OffsetProfile::reaches(double a, int R) const {
    const int c = round_half_away(bin_pos(a));
    return !(c + R < 0 || c - R >= static_cast<int>(v_.size()));
}

inline void OffsetProfile::add(double a, float w, int R, double R_level) {
    const int n = static_cast<int>(v_.size());
    const double fb = bin_pos(a);
    const int c = round_half_away(fb);
    if (c + R < 0 || c - R >= n) return;
#if defined(__SSE2__)
    // Inside the profile, one bin more (c + R + 1, at least R + 1/2 >= R_level from fb: it
    // gets + 0.0) makes the span a whole number of pairs: no scalar last bin, whose
    // |D| <= R_level test goes either way.
    if (c - R >= 0 && c + R + 1 <= n - 1) add_span(v_.data(), c - R, c + R + 1, fb, w, R_level);
    else add_span(v_.data(), std::max(0, c - R), std::min(n - 1, c + R), fb, w, R_level);
#else
    for (int j = std::max(0, c - R); j <= std::min(n - 1, c + R); ++j) {
        const double D = j - fb;
        if (std::abs(D) > R_level) continue;
        v_[j] += w * s_of_d(D);  // S(D), eq 12
    }
#endif
}

void OffsetProfile::fill_log_table(const std::vector<double>& values, double scale) {
    lv_.resize(values.size());
    // (log1p(0) is 0 without the call: about half the prominence bins are 0.)
    for (size_t i = 0; i < values.size(); ++i) lv_[i] = values[i] == 0 ? 0.0 : std::log1p(values[i] / scale);
}

void OffsetProfile::log_table(double scale) { fill_log_table(v_, scale); }

namespace {
// The element at size/2 of `v` in sorted order (v reordered; v not empty).
double upper_median_in_place(std::vector<double>& v) {
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
    return v[v.size() / 2];
}
}  // namespace

void OffsetProfile::build_prominence(int half_bins) {
    const int n = static_cast<int>(v_.size());
    pv_.assign(v_.size(), 0.0);
    prom_mad_ = 0;
    if (n == 0) return;
    // The background changes slowly (it is the median of a wide window): taken every quarter
    // window and interpolated between. The window's values are kept sorted as it slides: the
    // bins that leave and the bins that enter (a few per step, sorted) are merged into it in
    // one pass, so each median is a lookup.
    half_bins = std::max(1, half_bins);
    const int step = std::max(1, half_bins / 4);
    win_.clear();  // the window [lo, hi], sorted
    int lo = 0, hi = -1;
    auto background_at = [&](int c) {
        const int new_lo = std::max(0, c - half_bins), new_hi = std::min(n - 1, c + half_bins);
        leave_.assign(v_.begin() + lo, v_.begin() + std::max(lo, std::min(new_lo, hi + 1)));
        enter_.assign(v_.begin() + std::max(hi + 1, new_lo), v_.begin() + new_hi + 1);
        std::sort(leave_.begin(), leave_.end());
        std::sort(enter_.begin(), enter_.end());
        tmp_.clear();
        std::size_t j = 0, k = 0;
        for (const double x : win_) {
            if (j < leave_.size() && x == leave_[j]) {
                ++j;  // one copy of a value that leaves
                continue;
            }
            while (k < enter_.size() && enter_[k] < x) tmp_.push_back(enter_[k++]);
            tmp_.push_back(x);
        }
        while (k < enter_.size()) tmp_.push_back(enter_[k++]);
        win_.swap(tmp_);
        lo = new_lo;
        hi = new_hi;
        return win_.empty() ? 0.0 : win_[win_.size() / 2];
    };
    int c0 = 0;
    double b0 = background_at(0);
    while (c0 < n - 1) {
        const int c1 = std::min(n - 1, c0 + step);
        const double b1 = background_at(c1);
        for (int i = c0; i < c1; ++i) {
            const double f = static_cast<double>(i - c0) / (c1 - c0);
            pv_[static_cast<std::size_t>(i)] = v_[static_cast<std::size_t>(i)] - (b0 * (1 - f) + b1 * f);
        }
        c0 = c1;
        b0 = b1;
    }
    pv_[static_cast<std::size_t>(n - 1)] = v_[static_cast<std::size_t>(n - 1)] - b0;
    // Its noise: the median absolute rise or fall about the background.
    tmp_.resize(pv_.size());
    for (std::size_t i = 0; i < pv_.size(); ++i) tmp_[i] = std::abs(pv_[i]);
    prom_mad_ = upper_median_in_place(tmp_);
    for (double& p : pv_) p = std::max(0.0, p);
}

void OffsetProfile::prominence_log_table(double scale) { fill_log_table(pv_, scale); }

void OffsetProfile::finish() {
    tmp_ = v_;
    floor_ = upper_median_in_place(tmp_);
}

namespace {
// The per-row terms of LinePairModel::offset_through() and slope(0, y): every pixel of a
// level row has the same y. offset(x) evaluates ((x - p) - q) / d, the expression
// offset_through() evaluates, with its row terms p, q and d computed once per row.
struct RowTerms {
    double y = NAN, p = 0, q = 0, d = 1, s0 = 0;
    void update(const LinePairModel& m, double py) {
        if (py == y) return;
        y = py;
        const double t = py - m.y0;
        d = 1.0 + m.eps * t;
        p = (m.b - m.eps * m.xc) * t;
        q = m.k * t * t / d;
        s0 = m.slope(0, py);
    }
    double offset(double x) const { return (x - p - q) / d; }
#if defined(__SSE2__)
    // offset() of two pixels at once: the same operations in the same order in each lane.
    __m128d offset2(double x0, double x1) const {
        const __m128d x = _mm_set_pd(x1, x0);
        return _mm_div_pd(_mm_sub_pd(_mm_sub_pd(x, _mm_set1_pd(p)), _mm_set1_pd(q)), _mm_set1_pd(d));
    }
#endif
};

#if defined(__SSE2__)
// edge_weight() of two pixels at once, given the slopes s of the lines through them:
// each lane does edge_weight's operations in its order (no FMA in SSE2), so each
// weight is the same float; below the 30-degree gate, 0.
inline void edge_weight2(const EdgePixel& p0, const EdgePixel& p1, __m128d s, float amp_cap, float* w) {
    const __m128d gx = _mm_set_pd(p1.gx, p0.gx), gy = _mm_set_pd(p1.gy, p0.gy), amp = _mm_set_pd(p1.amp, p0.amp);
    const __m128d den = _mm_add_pd(_mm_mul_pd(amp, _mm_sqrt_pd(_mm_add_pd(_mm_set1_pd(1.0), _mm_mul_pd(s, s)))),
                                   _mm_set1_pd(1e-9));
    const __m128d c = _mm_div_pd(_mm_sub_pd(gx, _mm_mul_pd(s, gy)), den);
    const __m128d c2 = _mm_mul_pd(c, c);
    // std::min(p.amp, amp_cap) in float: amp_cap when it is smaller, else p.amp.
    const __m128 a = _mm_set_ps(0.0f, 0.0f, p1.amp, p0.amp), cap = _mm_set1_ps(amp_cap);
    const __m128 ac = _mm_or_ps(_mm_and_ps(_mm_cmplt_ps(cap, a), cap), _mm_andnot_ps(_mm_cmplt_ps(cap, a), a));
    const __m128d wd = _mm_and_pd(_mm_cmpge_pd(c2, _mm_set1_pd(0.75)), _mm_mul_pd(_mm_cvtps_pd(ac), c2));
    const __m128 wf = _mm_cvtpd_ps(wd);
    w[0] = _mm_cvtss_f32(wf);
    w[1] = _mm_cvtss_f32(_mm_shuffle_ps(wf, wf, 1));
}
#endif
}  // namespace

void OffsetProfile::build(const EdgeImage& edges, const LinePairModel& shape, double a_min, double a_max,
                          double R_level, float amp_cap) {
    reset(edges, a_min, a_max);
    const int R = static_cast<int>(std::ceil(R_level));
    // Two passes: each pixel's offset and weight (no branch on the weight's gate, which
    // mispredicts on texture and holds up the divisions behind it), then the votes of
    // the pixels with a weight. The same offsets, weights and sums in the same order.
    const auto& px = edges.pixels();
    const auto& rs = edges.row_start();
    aw_.resize(px.size());
    size_t na = 0;
    RowTerms row;
    for (size_t r = 0; r + 1 < rs.size(); ++r) {
        const std::uint32_t b = rs[r], e = rs[r + 1];
        if (b == e) continue;
        row.update(shape, px[b].y);
        std::uint32_t i = b;
#if defined(__SSE2__)
        const __m128d vs0 = _mm_set1_pd(row.s0), veps = _mm_set1_pd(shape.eps), va0 = _mm_set1_pd(shape.a[0]);
        for (; i + 2 <= e; i += 2) {
            const __m128d a = row.offset2(px[i].x, px[i + 1].x);
            const __m128d s = _mm_add_pd(vs0, _mm_mul_pd(veps, _mm_sub_pd(a, va0)));
            float w[2];
            edge_weight2(px[i], px[i + 1], s, amp_cap, w);
            aw_[na] = {_mm_cvtsd_f64(a), w[0]};
            na += w[0] > 0 ? 1 : 0;
            aw_[na] = {_mm_cvtsd_f64(_mm_unpackhi_pd(a, a)), w[1]};
            na += w[1] > 0 ? 1 : 0;
        }
#endif
        for (; i < e; ++i) {
            const double a = row.offset(px[i].x);
            const double s = row.s0 + shape.eps * (a - shape.a[0]);  // slope of the line through p
            const float w = edge_weight(px[i], s, amp_cap);
            aw_[na] = {a, w};
            na += w > 0 ? 1 : 0;
        }
    }
    for (size_t i = 0; i < na; ++i) add(aw_[i].a, aw_[i].w, R, R_level);
    finish();
}

void OffsetProfile::build_pair(const EdgeImage& edges, const LinePairModel& shape, const std::array<double, 2>& a_min,
                               const std::array<double, 2>& a_max, double R_level, float amp_cap,
                               std::array<OffsetProfile, 2>& p) {
    p[0].reset(edges, a_min[0], a_max[0]);
    p[1].reset(edges, a_min[1], a_max[1]);
    const int R = static_cast<int>(std::ceil(R_level));
    // Two passes, as in build(): each pixel's offset, and the few whose offset reaches
    // either (narrow) profile kept; then their weights (two at a time) and votes, in the
    // pixels' order. Most pixels are outside both profiles: they need no weight.
    const auto& px = edges.pixels();
    const auto& rs = edges.row_start();
    auto& cand = p[0].cand_;
    cand.resize(px.size() + 1);
    size_t nc = 0;
    RowTerms row;
    auto keep = [&](double a, std::uint32_t i, std::uint32_t in) {
        cand[nc] = {a, row.s0, i, in};
        nc += in != 0 ? 1 : 0;
    };
    auto reach_bits = [&](double a) {
        return static_cast<std::uint32_t>(p[0].reaches(a, R)) | (static_cast<std::uint32_t>(p[1].reaches(a, R)) << 1);
    };
    for (size_t r = 0; r + 1 < rs.size(); ++r) {
        const std::uint32_t b = rs[r], e = rs[r + 1];
        if (b == e) continue;
        row.update(shape, px[b].y);
        std::uint32_t i = b;
#if defined(__SSE2__)
        for (; i + 2 <= e; i += 2) {
            const __m128d a = row.offset2(px[i].x, px[i + 1].x);
            const int m0 = p[0].reach_mask(a, R), m1 = p[1].reach_mask(a, R);
            keep(_mm_cvtsd_f64(a), i, static_cast<std::uint32_t>((m0 & 1) | ((m1 & 1) << 1)));
            keep(_mm_cvtsd_f64(_mm_unpackhi_pd(a, a)), i + 1, static_cast<std::uint32_t>((m0 >> 1) | (m1 & 2)));
        }
#endif
        for (; i < e; ++i) {
            const double a = row.offset(px[i].x);
            keep(a, i, reach_bits(a));
        }
    }
    auto vote = [&](const Candidate& c, float w) {
        if (w <= 0) return;
        if (c.in & 1u) p[0].add(c.a, w, R, R_level);
        if (c.in & 2u) p[1].add(c.a, w, R, R_level);
    };
    size_t k = 0;
#if defined(__SSE2__)
    const __m128d veps = _mm_set1_pd(shape.eps), va0 = _mm_set1_pd(shape.a[0]);
    for (; k + 2 <= nc; k += 2) {
        const Candidate& c0 = cand[k];
        const Candidate& c1 = cand[k + 1];
        const __m128d s = _mm_add_pd(_mm_set_pd(c1.s0, c0.s0), _mm_mul_pd(veps, _mm_sub_pd(_mm_set_pd(c1.a, c0.a), va0)));
        float w[2];
        edge_weight2(px[c0.i], px[c1.i], s, amp_cap, w);
        vote(c0, w[0]);
        vote(c1, w[1]);
    }
#endif
    for (; k < nc; ++k) {
        const Candidate& c = cand[k];
        vote(c, edge_weight(px[c.i], c.s0 + shape.eps * (c.a - shape.a[0]), amp_cap));
    }
    p[0].finish();
    p[1].finish();
}

double line_likelihood(const EdgeImage& edges, const LinePairModel& m, int line, double R_level, float amp_cap) {
    const auto& px = edges.pixels();
    const auto& rs = edges.row_start();
    const double scale = edges.scale();
    const double Rf = R_level / scale;  // in full-resolution pixels
    double sum = 0;
    for (size_t r = 0; r + 1 < rs.size(); ++r) {
        const std::uint32_t b = rs[r], e = rs[r + 1];
        if (b == e) continue;
        const double y = px[b].y;
        const double xl = m.x(line, y);
        const double s = m.slope(line, y);
        // Pixels of a row are sorted by x: binary search the window [xl - R, xl + R].
        auto first = std::lower_bound(px.begin() + b, px.begin() + e, xl - Rf,
                                      [](const EdgePixel& p, double v) { return p.x < v; });
        for (auto it = first; it != px.begin() + e && it->x <= xl + Rf; ++it) {
            const double D = (it->x - xl) * scale;
            sum += edge_weight(*it, s, amp_cap) * std::exp(-D * D / 10.0);
        }
    }
    return sum;
}

}  // namespace seamtrack::vision
