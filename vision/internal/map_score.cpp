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
    SofD() {
        for (int i = 0; i < 8 * 64 + 2; ++i) t[i] = static_cast<float>(std::exp(-(i / 64.0) * (i / 64.0) / 10.0));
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
    for (; j + 1 <= j1; j += 2) {
        const __m128d D = _mm_sub_pd(_mm_set_pd(j + 1, j), vfb);
        const __m128d ad = _mm_andnot_pd(sign, D);
        const __m128d keep = _mm_cmple_pd(ad, vR);
        const __m128d A = _mm_min_pd(_mm_mul_pd(ad, k64), kmax);
        const __m128i I = _mm_cvttpd_epi32(A);
        const __m128d f = _mm_sub_pd(A, _mm_cvtepi32_pd(I));
        const int i0 = _mm_cvtsi128_si32(I), i1 = _mm_cvtsi128_si32(_mm_shuffle_epi32(I, 1));
        const __m128d t0 = _mm_set_pd(kSofD.t[i1], kSofD.t[i0]);
        const __m128d t1 = _mm_set_pd(kSofD.t[i1 + 1], kSofD.t[i0 + 1]);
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

float edge_weight(const EdgePixel& p, double s, float amp_cap) {
    // Line normal for x - s y = const is (1, -s)/sqrt(1 + s^2).
    const double c = (p.gx - s * p.gy) / (static_cast<double>(p.amp) * std::sqrt(1.0 + s * s) + 1e-9);
    const double c2 = c * c;
    if (c2 < 0.75) return 0.0f;  // more than 30 degrees off the line direction
    return static_cast<float>(std::min(p.amp, amp_cap) * c2);
}

void OffsetProfile::reset(const EdgeImage& edges, double a_min, double a_max) {
    bin_ = 1.0 / edges.scale();
    int e = 0;
    inv_exact_ = std::frexp(bin_, &e) == 0.5;  // a power of two: 1/bin is exact
    inv_bin_ = 1.0 / bin_;
    a_min_ = a_min;
    const int n = std::max(1, static_cast<int>(std::ceil((a_max - a_min) / bin_)) + 1);
    v_.assign(static_cast<size_t>(n), 0.0);
}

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
    add_span(v_.data(), std::max(0, c - R), std::min(n - 1, c + R), fb, w, R_level);
#else
    for (int j = std::max(0, c - R); j <= std::min(n - 1, c + R); ++j) {
        const double D = j - fb;
        if (std::abs(D) > R_level) continue;
        v_[j] += w * s_of_d(D);  // S(D), eq 12
    }
#endif
}

void OffsetProfile::log_table(double scale) {
    lv_.resize(v_.size());
    for (size_t i = 0; i < v_.size(); ++i) lv_[i] = std::log1p(v_[i] / scale);
}

void OffsetProfile::finish() {
    tmp_ = v_;
    std::nth_element(tmp_.begin(), tmp_.begin() + tmp_.size() / 2, tmp_.end());
    floor_ = tmp_[tmp_.size() / 2];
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
};
}  // namespace

void OffsetProfile::build(const EdgeImage& edges, const LinePairModel& shape, double a_min, double a_max,
                          double R_level, float amp_cap) {
    reset(edges, a_min, a_max);
    const int R = static_cast<int>(std::ceil(R_level));
    RowTerms row;
    for (const EdgePixel& p : edges.pixels()) {
        row.update(shape, p.y);
        const double a = row.offset(p.x);
        const double s = row.s0 + shape.eps * (a - shape.a[0]);  // slope of the line through p
        const float w = edge_weight(p, s, amp_cap);
        if (w > 0) add(a, w, R, R_level);
    }
    finish();
}

void OffsetProfile::build_pair(const EdgeImage& edges, const LinePairModel& shape, const std::array<double, 2>& a_min,
                               const std::array<double, 2>& a_max, double R_level, float amp_cap,
                               std::array<OffsetProfile, 2>& p) {
    p[0].reset(edges, a_min[0], a_max[0]);
    p[1].reset(edges, a_min[1], a_max[1]);
    const int R = static_cast<int>(std::ceil(R_level));
    RowTerms row;
    for (const EdgePixel& px : edges.pixels()) {
        row.update(shape, px.y);
        const double a = row.offset(px.x);
        // Most pixels are outside both (narrow) profiles, where add() does nothing: skip
        // their weight.
        const bool in0 = p[0].reaches(a, R), in1 = p[1].reaches(a, R);
        if (!in0 && !in1) continue;
        const double s = row.s0 + shape.eps * (a - shape.a[0]);
        const float w = edge_weight(px, s, amp_cap);
        if (w <= 0) continue;
        if (in0) p[0].add(a, w, R, R_level);
        if (in1) p[1].add(a, w, R, R_level);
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
