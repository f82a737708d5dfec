#include "vision/internal/subpixel_fit.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace seamtrack::vision {

namespace {

// The 8-bit sensor's ceiling: a sample within a grey level and a half of 255 is clipped (what
// lay there is unknown). A property of the pixel format, not a contrast threshold.
constexpr float kClippedGrey = 253.5f;
// A template row needs at least this many unclipped samples: a thin dark line on a clipped
// plate still has them, a line inside the clipped area has none.
constexpr int kMinUnclipped = 3;
// Such rows are left out of a template when they are at least 1/kClippedShareDen of its rows.
constexpr int kClippedShareDen = 4;

inline float sample_row(const std::uint8_t* row, int cols, double x) {
    if (x <= 0) return row[0];
    if (x >= cols - 1) return row[cols - 1];
    const int i = static_cast<int>(x);
    const float f = static_cast<float>(x - i);
    return row[i] * (1.0f - f) + row[i + 1] * f;
}

// sample_row at x_j = x(j) for j in [0, n), x increasing by one per j and all inside
// [0, cols - 1]: the same values, computed without a branch or a float-to-int conversion
// per sample. With i0 = int(x(0)), x(j) lies in [i0 + j, i0 + j + 1] (rounding is
// monotone, and the x(j) are x(0) plus integers), so interpolating from i0 + j with
// f = x(j) - (i0 + j) gives what sample_row gives: the same i and f, or, where x(j)
// rounded up to the integer i0 + j + 1, weight 1 on that same pixel. The last sample
// goes through sample_row, which clamps (x may round onto cols - 1).
template <class X>
inline void sample_span(const std::uint8_t* row, int cols, X x, int n, float* out) {
    const int i0 = static_cast<int>(x(0));
    for (int j = 0; j + 1 < n; ++j) {
        const float f = static_cast<float>(x(j) - static_cast<double>(i0 + j));
        out[j] = row[i0 + j] * (1.0f - f) + row[i0 + j + 1] * f;
    }
    if (n > 0) out[n - 1] = sample_row(row, cols, x(n - 1));
}

// sum of v[0, n) in double, added left to right, for n <= 128 values within +-256 (samples
// of an 8-bit row): when every value is 0 or at least 2^-15 in size, each is a multiple of
// 2^-38 and every partial sum (below 2^15) is a multiple of 2^-38 that double holds exactly,
// so the sum is exact in any order: four running sums with SSE2. Otherwise left to right.
inline double sum_in_order(const float* v, int n) {
#if defined(__SSE2__)
    if (n <= 128) {
        const __m128 tiny = _mm_set1_ps(0x1p-15f), zero = _mm_setzero_ps(), absm = _mm_castsi128_ps(_mm_set1_epi32(0x7fffffff));
        __m128 bad = _mm_setzero_ps();
        __m128d s0 = _mm_setzero_pd(), s1 = _mm_setzero_pd();
        int j = 0;
        for (; j + 4 <= n; j += 4) {
            const __m128 x = _mm_loadu_ps(v + j);
            bad = _mm_or_ps(bad, _mm_and_ps(_mm_cmplt_ps(_mm_and_ps(x, absm), tiny), _mm_cmpneq_ps(x, zero)));
            s0 = _mm_add_pd(s0, _mm_cvtps_pd(x));
            s1 = _mm_add_pd(s1, _mm_cvtps_pd(_mm_movehl_ps(x, x)));
        }
        double tail = 0;
        bool bad_tail = false;
        for (; j < n; ++j) {
            tail += v[j];
            bad_tail = bad_tail || (v[j] != 0 && std::abs(v[j]) < 0x1p-15f);
        }
        if (_mm_movemask_ps(bad) == 0 && !bad_tail) {
            const __m128d s = _mm_add_pd(s0, s1);
            return (_mm_cvtsd_f64(s) + _mm_cvtsd_f64(_mm_unpackhi_pd(s, s))) + tail;
        }
    }
#endif
    double sum = 0;
    for (int j = 0; j < n; ++j) sum += v[j];
    return sum;
}

// Sub-pixel position of an extremum at index i of v (parabola through i-1, i, i+1).
inline double parabolic(const float* v, int i) {
    const double l = v[i - 1], c = v[i], r = v[i + 1];
    const double den = l - 2 * c + r;
    if (std::abs(den) < 1e-12) return i;
    return i + std::clamp(0.5 * (l - r) / den, -0.5, 0.5);
}

// g = central difference of T (0 at the two ends); returns max |g|.
float central_difference(const std::vector<float>& T, std::vector<float>& g) {
    const int nt = static_cast<int>(T.size());
    g.assign(nt, 0.0f);
    float gmax = 0;
    for (int i = 1; i + 1 < nt; ++i) {
        g[i] = 0.5f * (T[i + 1] - T[i - 1]);
        gmax = std::max(gmax, std::abs(g[i]));
    }
    return gmax;
}

// A significant extremum of the template's derivative g: a local maximum of |g| of at least 0.4 gmax.
inline bool is_significant_edge(const std::vector<float>& g, float gmax, int i) {
    const float a = std::abs(g[i]);
    return a >= 0.4f * gmax && a >= std::abs(g[i - 1]) && a >= std::abs(g[i + 1]);
}

// The calibration line's feature in its template (derivative g, centre at index W).
bool calibration_feature(const std::vector<float>& g, float gmax, int W, int thin_max, LineEvidence& ev) {
    const int nt = static_cast<int>(g.size());
    // A thin scribed line: two significant edges of opposite sign, close together. Of
    // all such pairs, the one centred nearest the model line (a bright parallel scratch
    // a few pixels away must not be paired with the line's own edge).
    int bi = -1, bj = -1;
    double best = 1e9;
    for (int i = 2; i + 2 < nt; ++i) {
        if (!is_significant_edge(g, gmax, i)) continue;
        for (int j = i + 1; j + 2 < nt && j - i <= thin_max; ++j) {
            if (!is_significant_edge(g, gmax, j) || (g[j] > 0) == (g[i] > 0)) continue;
            const double dist = std::abs(0.5 * (i + j) - W);
            if (dist < best) { best = dist; bi = i; bj = j; }
            break;  // the nearest opposite edge to the right pairs with i
        }
    }
    if (bi >= 0) {
        ev.shape = LineShape::kRidge;
        const double p1 = parabolic(g.data(), bi), p2 = parabolic(g.data(), bj);
        ev.feature_d = 0.5 * (p1 + p2) - W;
        ev.half_width = 0.5 * (p2 - p1);
        ev.contrast = std::min(std::abs(g[bi]), std::abs(g[bj])) * 2.0;
        return true;
    }
    // No such pair: the strongest edge of either sign, a step.
    int ipos = -1, ineg = -1;
    for (int i = 2; i + 2 < nt; ++i) {
        if (g[i] > 0 && (ipos < 0 || g[i] > g[ipos])) ipos = i;
        if (g[i] < 0 && (ineg < 0 || g[i] < g[ineg])) ineg = i;
    }
    const int i = std::abs(g[std::max(ipos, 0)]) >= std::abs(g[std::max(ineg, 0)]) ? ipos : ineg;
    if (i < 0) return false;
    ev.shape = LineShape::kStep;
    ev.feature_d = parabolic(g.data(), i) - W;
    ev.contrast = std::abs(g[i]) * 2.0;
    return true;
}

// The groove's feature in its template (derivative g, centre at index W).
bool groove_feature(const std::vector<float>& g, float gmax, int W, int thin_max, LineEvidence& ev) {
    const int nt = static_cast<int>(g.size());
    // Groove: the structure facing the calibration line (left) decides. The
    // leftmost significant edge; if an opposite edge follows within a thin
    // line's width it is an engraved groove (centre), else the bevel edge.
    int e1 = -1;
    for (int i = 2; i + 2 < nt; ++i) {
        if (is_significant_edge(g, gmax, i)) { e1 = i; break; }
    }
    if (e1 < 0) return false;
    int e2 = -1;
    for (int i = e1 + 1; i + 2 < nt && i - e1 <= thin_max; ++i) {
        if ((g[i] > 0) != (g[e1] > 0) && is_significant_edge(g, gmax, i)) { e2 = i; break; }
    }
    if (e2 >= 0) {
        ev.shape = LineShape::kRidge;
        ev.feature_d = 0.5 * (parabolic(g.data(), e1) + parabolic(g.data(), e2)) - W;
        ev.half_width = 0.5 * (parabolic(g.data(), e2) - parabolic(g.data(), e1));
        ev.contrast = std::min(std::abs(g[e1]), std::abs(g[e2])) * 2.0;
    } else {
        ev.shape = LineShape::kStep;
        ev.feature_d = parabolic(g.data(), e1) - W;
        ev.contrast = std::abs(g[e1]) * 2.0;
    }
    return true;
}

// Compare-exchange: x = min, y = max (branch-free).
inline void compare_swap(float& x, float& y) {
    const float lo = std::min(x, y), hi = std::max(x, y);
    x = lo;
    y = hi;
}

// Sorts s[0, 8) (a sorting network: 19 compare-exchanges, no branches).
inline void sort8(float* s) {
    compare_swap(s[0], s[2]); compare_swap(s[1], s[3]); compare_swap(s[4], s[6]); compare_swap(s[5], s[7]);
    compare_swap(s[0], s[4]); compare_swap(s[1], s[5]); compare_swap(s[2], s[6]); compare_swap(s[3], s[7]);
    compare_swap(s[0], s[1]); compare_swap(s[2], s[3]); compare_swap(s[4], s[5]); compare_swap(s[6], s[7]);
    compare_swap(s[2], s[4]); compare_swap(s[3], s[5]);
    compare_swap(s[1], s[4]); compare_swap(s[3], s[6]);
    compare_swap(s[1], s[2]); compare_swap(s[3], s[4]); compare_swap(s[5], s[6]);
}

// Moves the v of a[0, n) with lo <= v < hi to the front (in order); returns how many.
inline int keep_in_range(float* a, int n, float lo, float hi) {
    int j = 0, i = 0;
#if defined(__SSE2__)
    // The tests four at a time, the moves still one by one (branch-free).
    const __m128 l = _mm_set1_ps(lo), h = _mm_set1_ps(hi);
    for (; i + 4 <= n; i += 4) {
        const __m128 v = _mm_loadu_ps(a + i);
        const auto m = static_cast<unsigned>(_mm_movemask_ps(_mm_and_ps(_mm_cmpge_ps(v, l), _mm_cmplt_ps(v, h))));
        const float v0 = a[i], v1 = a[i + 1], v2 = a[i + 2], v3 = a[i + 3];
        a[j] = v0; j += static_cast<int>(m & 1u);
        a[j] = v1; j += static_cast<int>((m >> 1) & 1u);
        a[j] = v2; j += static_cast<int>((m >> 2) & 1u);
        a[j] = v3; j += static_cast<int>(m >> 3);
    }
#endif
    for (; i < n; ++i) {
        const float v = a[i];
        a[j] = v;
        j += (v >= lo && v < hi) ? 1 : 0;
    }
    return j;
}

// The k-th smallest of a[0, n) (a is reordered): the same value std::nth_element puts
// at a[k] (the k-th smallest is one value, whatever selects it), selected without
// data-dependent branches, which on these noisy profiles costs a fraction of
// nth_element's mispredicted comparisons. No NaNs or infinities.
// A long array is first narrowed in one counting pass: four pivots from a sorted sample
// of eight, the interval between two of them (or beyond the outer ones) that holds the
// k-th, and only that interval's values kept. Then: median-of-three pivot, counted, and
// the side holding the k-th compacted in place, down to at most 8, which are sorted.
inline float kth_smallest(float* a, int n, int k) {
    int lo = 0, hi = n;  // the k-th of the whole is in a[lo, hi)
    if (n >= 64) {
        float s[8];
        for (int i = 0; i < 8; ++i) s[i] = a[(2 * i + 1) * n / 16];
        sort8(s);
        const float p0 = s[2], p1 = s[3], p2 = s[4], p3 = s[5];
        int c0 = 0, c1 = 0, c2 = 0, c3 = 0;  // values below each pivot
        for (int i = 0; i < n; ++i) {
            const float v = a[i];
            c0 += v < p0 ? 1 : 0;
            c1 += v < p1 ? 1 : 0;
            c2 += v < p2 ? 1 : 0;
            c3 += v < p3 ? 1 : 0;
        }
        float pl = -INFINITY, ph = INFINITY;
        int below = 0;  // values below pl
        if (k < c0) { ph = p0; }
        else if (k < c1) { pl = p0; ph = p1; below = c0; }
        else if (k < c2) { pl = p1; ph = p2; below = c1; }
        else if (k < c3) { pl = p2; ph = p3; below = c2; }
        else { pl = p3; below = c3; }
        hi = keep_in_range(a, n, pl, ph);
        k -= below;
    }
    while (hi - lo > 8) {
        const float x0 = a[lo], x1 = a[lo + (hi - lo) / 2], x2 = a[hi - 1];
        const float p = std::max(std::min(x0, x1), std::min(std::max(x0, x1), x2));
        int nl = 0, ne = 0;
        for (int i = lo; i < hi; ++i) {
            nl += a[i] < p ? 1 : 0;
            ne += a[i] == p ? 1 : 0;
        }
        const int kk = k - lo;
        if (kk >= nl && kk < nl + ne) return p;
        int j = lo;
        if (kk < nl) {
            for (int i = lo; i < hi; ++i) {
                const float v = a[i];
                a[j] = v;
                j += v < p ? 1 : 0;
            }
        } else {
            for (int i = lo; i < hi; ++i) {
                const float v = a[i];
                a[j] = v;
                j += v > p ? 1 : 0;
            }
            k = lo + (kk - nl - ne);
        }
        hi = j;
    }
    // The last few (at most 8) through the sorting network, padded above with +inf (an
    // insertion sort's comparisons mispredict).
    float s[8];
    for (int i = 0; i < 8; ++i) s[i] = lo + i < hi ? a[lo + i] : INFINITY;
    sort8(s);
    return s[k - lo];
}

constexpr int kTemplateRows = 288;  // most profiles a template's column medians read
constexpr int kMaxHalf = 16;  // most half_window and max_shift the per-row match's stack buffers hold
constexpr int kShiftBlock = 8;  // shifts whose dot products are summed together, in registers
// prof_ holds this many floats past its last row: a block of shifts may read up to
// kShiftBlock - 1 samples past a row's end (results that are not used).
constexpr size_t kProfileSlack = kShiftBlock;

// dots[i] = sum over j = 0..N-1, in that order, of P0[j + i] * tc[j], for the
// kShiftBlock shifts i: the block's sums stay in registers (one pass over the template).
// In float (four lanes to a register, no conversions): at most 33 products of values
// within +-255, whose sum float holds to about 1e-7 of its size.
inline void dot_block(const float* P0, const float* tc, int N, double* dots) {
#if defined(__SSE2__)
    // The eight shifts' sums in two registers, each lane adding its products in the
    // order j = 0..N-1 as the loop below does (GCC vectorises that loop across j with
    // a transpose per step instead).
    static_assert(kShiftBlock == 8, "two registers of four shifts");
    __m128 a0 = _mm_setzero_ps(), a1 = _mm_setzero_ps();
    for (int j = 0; j < N; ++j) {
        const __m128 t = _mm_set1_ps(tc[j]);
        a0 = _mm_add_ps(a0, _mm_mul_ps(_mm_loadu_ps(P0 + j), t));
        a1 = _mm_add_ps(a1, _mm_mul_ps(_mm_loadu_ps(P0 + j + 4), t));
    }
    alignas(16) float acc[kShiftBlock];
    _mm_store_ps(acc, a0);
    _mm_store_ps(acc + 4, a1);
#else
    float acc[kShiftBlock] = {};
    for (int j = 0; j < N; ++j) {
        const float t = tc[j];
        const float* Pj = P0 + j;
        for (int i = 0; i < kShiftBlock; ++i) acc[i] += Pj[i] * t;
    }
#endif
    for (int i = 0; i < kShiftBlock; ++i) dots[i] = acc[i];
}

// dot_block for two rows (Pa, Pb) at once: each row's sums as dot_block adds them.
inline void dot_block2(const float* Pa, const float* Pb, const float* tc, int N, double* dotsa, double* dotsb) {
#if defined(__SSE2__)
    __m128 a0 = _mm_setzero_ps(), a1 = _mm_setzero_ps(), b0 = _mm_setzero_ps(), b1 = _mm_setzero_ps();
    for (int j = 0; j < N; ++j) {
        const __m128 t = _mm_set1_ps(tc[j]);
        a0 = _mm_add_ps(a0, _mm_mul_ps(_mm_loadu_ps(Pa + j), t));
        a1 = _mm_add_ps(a1, _mm_mul_ps(_mm_loadu_ps(Pa + j + 4), t));
        b0 = _mm_add_ps(b0, _mm_mul_ps(_mm_loadu_ps(Pb + j), t));
        b1 = _mm_add_ps(b1, _mm_mul_ps(_mm_loadu_ps(Pb + j + 4), t));
    }
    alignas(16) float acc[2 * kShiftBlock];
    _mm_store_ps(acc, a0);
    _mm_store_ps(acc + 4, a1);
    _mm_store_ps(acc + 8, b0);
    _mm_store_ps(acc + 12, b1);
    for (int i = 0; i < kShiftBlock; ++i) {
        dotsa[i] = acc[i];
        dotsb[i] = acc[kShiftBlock + i];
    }
#else
    dot_block(Pa, tc, N, dotsa);
    dot_block(Pb, tc, N, dotsb);
#endif
}

// The running sums of a row profile P (n samples; c1 of P, c2 of P^2, in double) and the
// dot products of its ns shifts with tc (N samples) into dots: the sums ncc_over_shifts()
// works from. ncc_sums2: the same for two rows at once (each row's sums in its own
// order, interleaved: two rows' dependent additions overlap).
inline void ncc_sums(const float* P, int n, const float* P0, const float* tc, int N, int ns, double* c1, double* c2,
                     double* dots) {
    c1[0] = c2[0] = 0;
    for (int j = 0; j < n; ++j) {
        c1[j + 1] = c1[j] + P[j];
        c2[j + 1] = c2[j] + static_cast<double>(P[j]) * P[j];
    }
    // The dot products of all shifts at once, kShiftBlock shifts per pass over the
    // template (the shift innermost: it vectorises); each shift's sum still adds its
    // terms in the order j = 0..N-1, so the values are the same as one dot product
    // after the other.
    for (int i = 0; i < ns; i += kShiftBlock) dot_block(P0 + i, tc, N, dots + i);
}

inline void ncc_sums2(const float* Pa, const float* Pb, int n, int off, const float* tc, int N, int ns, double* c1a,
                      double* c2a, double* c1b, double* c2b, double* dotsa, double* dotsb) {
    c1a[0] = c2a[0] = c1b[0] = c2b[0] = 0;
    for (int j = 0; j < n; ++j) {
        c1a[j + 1] = c1a[j] + Pa[j];
        c2a[j + 1] = c2a[j] + static_cast<double>(Pa[j]) * Pa[j];
        c1b[j + 1] = c1b[j] + Pb[j];
        c2b[j + 1] = c2b[j] + static_cast<double>(Pb[j]) * Pb[j];
    }
    for (int i = 0; i < ns; i += kShiftBlock) dot_block2(Pa + off + i, Pb + off + i, tc, N, dotsa + i, dotsb + i);
}

// NCC of the row profile P (2S+1 samples, the template's centre at S) against the zero-mean
// template tc (2W+1 samples; sum tc_sum, sum of squares tn) at each shift in [-max_shift,
// max_shift] into ncc (index shift + max_shift), from the row's sums (ncc_sums); returns
// the index of the best.
// The window's mean and spread come from running sums of the row, and the
// correlation uses the zero-mean template, so each shift costs one dot product:
// sum (P - pm)(T - tm) = sum P (T - tm) - pm sum (T - tm).
// Also each shift's sum (P - pm)^2 into pnv and sum (P - pm) tc into numv.
inline int ncc_over_shifts(const double* c1, const double* c2, const double* dots, int S, int W, int max_shift,
                           double tc_sum, double tn, float* ncc, double* pnv, double* numv) {
    const int N = 2 * W + 1, ns = 2 * max_shift + 1;
    int s = -max_shift;
#if defined(__SSE2__)
    // Two shifts at a time: each lane does the loop's operations below in its order, so
    // each value is the same double (and float); the flat-window test is a select.
    const __m128d vN = _mm_set1_pd(N), vtc = _mm_set1_pd(tc_sum), vtn = _mm_set1_pd(tn);
    const __m128d eps9 = _mm_set1_pd(1e-9), eps12 = _mm_set1_pd(1e-12);
    for (; s + 1 <= max_shift; s += 2) {
        const int b = S - W + s, i = s + max_shift;
        const __m128d sum1 = _mm_sub_pd(_mm_loadu_pd(c1 + b + N), _mm_loadu_pd(c1 + b));
        const __m128d sum2 = _mm_sub_pd(_mm_loadu_pd(c2 + b + N), _mm_loadu_pd(c2 + b));
        const __m128d pm = _mm_div_pd(sum1, vN);
        const __m128d pn = _mm_sub_pd(sum2, _mm_mul_pd(sum1, pm));
        const __m128d num = _mm_sub_pd(_mm_loadu_pd(dots + i), _mm_mul_pd(pm, vtc));
        _mm_storeu_pd(pnv + i, pn);
        _mm_storeu_pd(numv + i, num);
        // std::max(1e-9, 1e-12 * sum2): 1e-12 * sum2 when 1e-9 < it.
        const __m128d t = _mm_mul_pd(eps12, sum2);
        const __m128d lim = _mm_or_pd(_mm_and_pd(_mm_cmplt_pd(eps9, t), t), _mm_andnot_pd(_mm_cmplt_pd(eps9, t), eps9));
        const __m128d flat = _mm_cmpgt_pd(pn, lim);
        const __m128 q = _mm_cvtpd_ps(_mm_div_pd(num, _mm_sqrt_pd(_mm_mul_pd(pn, vtn))));
        const __m128 fl = _mm_castsi128_ps(_mm_shuffle_epi32(_mm_castpd_si128(flat), 0x08));  // the lanes' low words
        const __m128 r = _mm_or_ps(_mm_and_ps(fl, q), _mm_andnot_ps(fl, _mm_set1_ps(-1.0f)));
        _mm_storel_pi(reinterpret_cast<__m64*>(ncc + i), r);
    }
#endif
    for (; s <= max_shift; ++s) {
        const int b = S - W + s;
        const double sum1 = c1[b + N] - c1[b], sum2 = c2[b + N] - c2[b];
        const double pm = sum1 / N;
        const double pn = sum2 - sum1 * pm;
        const double num = dots[s + max_shift] - pm * tc_sum;
        const int i = s + max_shift;
        pnv[i] = pn;
        numv[i] = num;
        // (A flat window: the running sums leave rounding of the order 1e-16 x sum2.)
        ncc[i] = pn > std::max(1e-9, 1e-12 * sum2) ? static_cast<float>(num / std::sqrt(pn * tn)) : -1.0f;
    }
    int best = 0;  // the first of the largest
    for (int i = 1; i < ns; ++i) best = ncc[i] > ncc[best] ? i : best;
    return best;
}

// Noise: rms of the row profile P (window mean pm) against the zero-mean template tc at
// the matched shift, from the sums the NCC already has: sum ((P - pm) - tc)^2 =
// sum (P - pm)^2 - 2 sum (P - pm) tc + sum tc^2.
inline double match_noise(double pn, double num, double tn, int W) {
    return std::sqrt(std::max(0.0, pn - 2.0 * num + tn) / (2 * W + 1));
}

}  // namespace

int SubpixelFitter::template_profiles(const cv::Mat& gray, const LinePairModel& m, int line, const SubpixelOptions& opt,
                                      LineEvidence& ev, int& clipped_rows) {
    clipped_rows = 0;
    const int W = opt.half_window, S = opt.half_window + opt.max_shift, n = 2 * S + 1;
    const int cols = gray.cols;
    // Written in place (no push_back): at most one profile per visited row.
    const int max_rows = (gray.rows + opt.row_step - 1) / opt.row_step;
    if (prof_.size() < static_cast<size_t>(max_rows) * n + kProfileSlack)
        prof_.resize(static_cast<size_t>(max_rows) * n + kProfileSlack);
    if (prof_y_.size() < static_cast<size_t>(max_rows)) {
        prof_y_.resize(static_cast<size_t>(max_rows));
        prof_clipped_.resize(static_cast<size_t>(max_rows));
    }
    int rows = 0;
    ev.rows_read = max_rows;
    for (int y = 0; y < gray.rows; y += opt.row_step) {
        const double xl = m.x(line, y);
        if (xl >= 0 && xl < cols) ++ev.rows_in_view;
        if (xl - S < 0 || xl + S > cols - 1) continue;
        const std::uint8_t* row = gray.ptr<std::uint8_t>(y);
        float* out = &prof_[static_cast<size_t>(rows) * n];
        sample_span(row, cols, [xl, S](int j) { return xl + (j - S); }, n, out);
        int unclipped = 0;
        for (int j = 0; j < n; ++j) unclipped += out[j] < kClippedGrey ? 1 : 0;
        const bool clipped = unclipped < kMinUnclipped;
        clipped_rows += clipped ? 1 : 0;
        prof_clipped_[static_cast<size_t>(rows)] = clipped ? 1 : 0;
        prof_y_[static_cast<size_t>(rows)] = y;
        double mean = sum_in_order(out + (S - W), 2 * W + 1);
        mean /= (2 * W + 1);
        const float fm = static_cast<float>(mean);
        for (int j = 0; j < n; ++j) out[j] -= fm;
        ++rows;
    }
    prof_rows_ = rows;
    return rows;
}

void SubpixelFitter::column_medians(int rows, int n, int first, int count, float* out) {
    // A template is the median of at most kTemplateRows rows: every 2nd profile of a
    // precise pass over 576 rows (each row is still matched to it).
    const int stride = (rows + kTemplateRows - 1) / kTemplateRows;
    const int used = (rows + stride - 1) / stride;
    col_.resize(used);
    for (int j = 0; j < count; ++j) {
        for (int r = 0, i = 0; r < rows; r += stride, ++i) col_[i] = prof_[static_cast<size_t>(r) * n + (first + j)];
        out[j] = kth_smallest(col_.data(), used, used / 2);
    }
}

bool SubpixelFitter::build_template(const cv::Mat& gray, const LinePairModel& m, int line, const SubpixelOptions& opt,
                                    LineEvidence& ev) {
    ev = LineEvidence{};
    int clipped_rows = 0;
    const int rows = template_profiles(gray, m, line, opt, ev, clipped_rows);
    if (kClippedShareDen * clipped_rows < rows && template_from_profiles(rows, line, opt, ev)) return true;
    if (clipped_rows == 0) return false;
    // A row clipped white across the whole span shows nothing of the line (a glare or an
    // over-exposure that saturates plate and line alike), and the median drifts towards such
    // rows' flat profile: where they are a quarter of the rows or more, it flattens the line's
    // shape or leaves no template at all, although the line may be plain on the other rows.
    // Then, and where no template stands from every row, the template is built from the
    // other rows alone, and only they are matched (docs/algorithm.md section 7). Fewer, the
    // median is robust to them, and the line is placed as before.
    const int in_view = ev.rows_in_view, read = ev.rows_read;
    ev = LineEvidence{};
    ev.rows_in_view = in_view;
    ev.rows_read = read;
    return template_from_profiles(drop_clipped_profiles(rows, 2 * (opt.half_window + opt.max_shift) + 1), line, opt,
                                  ev);
}

int SubpixelFitter::drop_clipped_profiles(int rows, int n) {
    int kept = 0;
    for (int r = 0; r < rows; ++r) {
        if (prof_clipped_[static_cast<size_t>(r)] != 0) continue;
        if (kept != r) {
            std::copy_n(&prof_[static_cast<size_t>(r) * n], n, &prof_[static_cast<size_t>(kept) * n]);
            prof_y_[static_cast<size_t>(kept)] = prof_y_[static_cast<size_t>(r)];
        }
        ++kept;
    }
    prof_rows_ = kept;
    return kept;
}

bool SubpixelFitter::template_from_profiles(int rows, int line, const SubpixelOptions& opt, LineEvidence& ev) {
    const int W = opt.half_window, S = opt.half_window + opt.max_shift, n = 2 * S + 1;
    auto& T = tmpl_line_[line];
    T.assign(2 * W + 1, 0.0f);
    if (rows < 8) return false;
    // Median across rows per column: robust to flame, sparks, wear and scratches.
    column_medians(rows, n, S - W, 2 * W + 1, T.data());
    // Derivative of the template and its significant extrema.
    const float gmax = central_difference(T, tmpl_);
    if (gmax <= 0) return false;
    // A scribed or engraved line is narrower than this (edge to edge).
    const int thin_max = std::max(3, opt.max_line_px > 0 ? opt.max_line_px : W);
    const bool found = line == kCalibration ? calibration_feature(tmpl_, gmax, W, thin_max, ev)
                                            : groove_feature(tmpl_, gmax, W, thin_max, ev);
    if (found && ev.shape == LineShape::kStep && opt.wide_second_look && S > W)
        other_edge_beyond(rows, line, n, S, W, gmax, thin_max, ev);
    return found;
}

void SubpixelFitter::other_edge_beyond(int rows, int line, int n, int S, int W, float gmax, int thin_max,
                                       LineEvidence& ev) {
    // A lone edge may be one side of a wide line whose other edge lies just beyond the
    // template's end: a groove 12 px wide, the model 2 px off its centre, leaves its far edge
    // 8 px out, where the template (W either side) has no derivative left to show it. The
    // profiles span the search shifts too (S either side): their median over that span is
    // looked at for an opposite edge of at least the same significance within a thin
    // line's width of the lone one (seed 1, sweep sequence 91: the step taken on an engraved
    // groove's left edge, asserted 5.5 px off at 0.99). Found: the line is that ridge.
    // The template (tmpl_line_[line]) is that median over the middle 2 W + 1 columns already:
    // only the columns either side of it are taken here.
    const int side = S - W;
    wtmpl_.assign(static_cast<size_t>(n), 0.0f);
    column_medians(rows, n, 0, side, wtmpl_.data());
    const auto& T = tmpl_line_[line];
    std::copy(T.begin(), T.end(), wtmpl_.begin() + side);
    column_medians(rows, n, S + W + 1, side, wtmpl_.data() + S + W + 1);
    central_difference(wtmpl_, wgrad_);
    const int e1 = static_cast<int>(std::lround(ev.feature_d)) + S;
    if (e1 < 2 || e1 + 2 >= n || !is_significant_edge(wgrad_, gmax, e1)) return;
    int e2 = -1;
    double best = 1e9;
    // The groove's own structure lies to the right of its facing edge (groove_feature): only
    // there; the calibration line's, on either side.
    const int j_lo = line == kGroove ? e1 + 1 : std::max(2, e1 - thin_max);
    for (int j = j_lo; j + 2 < n && j <= e1 + thin_max; ++j) {
        if ((wgrad_[j] > 0) == (wgrad_[e1] > 0) || !is_significant_edge(wgrad_, gmax, j)) continue;
        // Only an edge the template could not show (beyond its end), nearest the lone one.
        if (j >= S - W + 2 && j + 2 < S + W + 1) continue;
        if (std::abs(j - e1) < best) {
            best = std::abs(j - e1);
            e2 = j;
        }
    }
    if (e2 < 0) return;
    const double p1 = parabolic(wgrad_.data(), std::min(e1, e2)), p2 = parabolic(wgrad_.data(), std::max(e1, e2));
    ev.shape = LineShape::kRidge;
    ev.feature_d = 0.5 * (p1 + p2) - S;
    ev.half_width = 0.5 * (p2 - p1);
    ev.contrast = std::min(std::abs(wgrad_[e1]), std::abs(wgrad_[e2])) * 2.0;
}

int SubpixelFitter::median_profile(const cv::Mat& gray, const LinePairModel& m, int line, int d_lo, int d_hi,
                                   int row_step, std::vector<float>& out, int clipped_skip, int* clipped_rows) {
    const int n = d_hi - d_lo + 1, cols = gray.cols;
    if (n < 8) {  // too narrow to say anything (e.g. a pair whose lines have crossed)
        out.assign(static_cast<size_t>(std::max(n, 0)), 0.0f);
        return 0;
    }
    // Column-major (one column of `max_rows` per sample across the line), so that each
    // column's median selects in place: the same values in the same order as gathering
    // them from row-major profiles, hence the same median.
    const int max_rows = (gray.rows + row_step - 1) / row_step;
    if (colmaj_.size() < static_cast<size_t>(max_rows) * n) colmaj_.resize(static_cast<size_t>(max_rows) * n);
    float* cm = colmaj_.data();
    float* rowbuf = row_tmp_.data();
    if (row_tmp_.size() < static_cast<size_t>(n)) {
        row_tmp_.resize(n);
        rowbuf = row_tmp_.data();
    }
    int rows = 0;
    if (clipped_rows) *clipped_rows = 0;
    for (int y = 0; y < gray.rows; y += row_step) {
        const double xl = m.x(line, y);
        if (xl + d_lo < 0 || xl + d_hi > cols - 1) continue;
        const std::uint8_t* row = gray.ptr<std::uint8_t>(y);
        sample_span(row, cols, [xl, d_lo](int j) { return xl + d_lo + j; }, n, rowbuf);
        // A row whose first `count` samples are (nearly) all clipped says nothing about what
        // lies there.
        const auto all_clipped = [rowbuf](int count) {
            int clipped = 0;
            for (int j = 0; j < count; ++j) clipped += rowbuf[j] >= kClippedGrey ? 1 : 0;
            return 10 * clipped >= 9 * count;
        };
        // Skip it rather than let it flatten the median.
        if (clipped_skip > 0 && all_clipped(clipped_skip)) continue;
        if (clipped_rows && all_clipped(n)) ++*clipped_rows;
        double mean = sum_in_order(rowbuf, n);
        mean /= n;
        const float fm = static_cast<float>(mean);
        for (int j = 0; j < n; ++j) cm[static_cast<size_t>(j) * max_rows + rows] = rowbuf[j] - fm;
        ++rows;
    }
    out.assign(n, 0.0f);
    if (rows < 8) return rows;
    for (int j = 0; j < n; ++j) {
        float* c = cm + static_cast<size_t>(j) * max_rows;
        out[j] = kth_smallest(c, rows, rows / 2);
    }
    return rows;
}

float SubpixelFitter::smoothed_gradient() {
    const int n = static_cast<int>(wide_.size());
    grad_.assign(n, 0.0f);
    float gmax = 0;
    for (int i = 2; i + 2 < n; ++i) {
        grad_[i] = 0.25f * ((wide_[i + 1] + wide_[i + 2]) - (wide_[i - 1] + wide_[i - 2]));
        gmax = std::max(gmax, std::abs(grad_[i]));
    }
    return gmax;
}

double SubpixelFitter::groove_facing_edge(const cv::Mat& gray, const LinePairModel& m, int left_px, int right_px,
                                          int thin_px, int row_step, double* weak_left) {
    if (weak_left) *weak_left = 0.0;
    // Rows whose facing side is all clipped (a glare or an over-exposure that saturates
    // both the plate and a bright bevel) are left out: they cannot show a facing edge, and
    // where they are many, the rows that can would be outvoted by flat ones, and the bevel's
    // far edge (bright bevel to dark gap) would be taken for the groove.
    if (median_profile(gray, m, kGroove, -left_px, right_px, row_step, wide_, std::max(0, left_px - 3)) < 8) return 0.0;
    const int n = static_cast<int>(wide_.size());
    const float gmax = smoothed_gradient();
    // The current position must sit on the structure: one of its strong edges within a
    // thin line's width.
    const int here = left_px, thin = std::min(thin_px, right_px - 3);
    float ghere = 0;
    for (int i = std::max(2, here - thin); i <= std::min(n - 3, here + thin); ++i) ghere = std::max(ghere, std::abs(grad_[i]));
    if (gmax <= 0 || ghere < 0.5f * gmax) return 0.0;
    // Ripple of the median profile: the typical |gradient| where there is no structure.
    col_.assign(grad_.begin() + 2, grad_.end() - 2);
    for (float& v : col_) v = std::abs(v);
    std::nth_element(col_.begin(), col_.begin() + col_.size() / 2, col_.end());
    const float ripple = col_[col_.size() / 2];
    const float floor_g = std::max(0.15f * gmax, 6.0f * ripple);  // relative only: no grey-level floor
    auto is_edge = [&](int i) {
        const float a = std::abs(grad_[i]);
        return a >= floor_g && a >= std::abs(grad_[i - 1]) && a >= std::abs(grad_[i + 1]);
    };
    // Leftmost coherent edge (a share of the strongest, well above the ripple). An opposite edge right after it makes it a thin line,
    // whose centre is the truth; otherwise it is the bevel edge itself.
    double shift = 0.0;
    int found = -1;
    for (int i = 3; i + 3 < n && i <= here + thin; ++i) {
        if (!is_edge(i)) continue;
        found = i;
        bool thin_line = false;
        for (int j = i + 2; j + 3 < n && j - i <= thin; ++j)
            if (is_edge(j) && (grad_[j] > 0) != (grad_[i] > 0)) {
                // An engraved groove: its centre, on whichever side (the coarse levels may
                // sit on either of its edges, and the template only sees one of them then).
                const double centre = 0.5 * (i + j) - here;
                shift = std::abs(centre) > 1.0 ? centre : 0.0;
                thin_line = true;
                break;
            }
        if (!thin_line) shift = i - here < -2.0 ? i - here : 0.0;  // small corrections are the template's job
        break;
    }
    // Left of what was found (and of the groove line), every edge is under floor_g. One that still stands as far
    // above the ripple as a move needs, short only of the share of the strongest edge, may be
    // the facing edge of a bevel whose far edge or kerf is what was found: a faint bevel band
    // beside a deep kerf, or one washed out by a glare, shows its facing edge at a tenth of
    // the kerf's.
    if (weak_left && found > 0) {
        const float weak_floor = 6.0f * ripple;
        float best = 0;
        for (int i = 3; i + 3 < n && i < std::min(found, here) - thin; ++i) {
            const float a = std::abs(grad_[i]);
            if (a >= weak_floor && a > best && a >= std::abs(grad_[i - 1]) && a >= std::abs(grad_[i + 1])) {
                best = a;
                *weak_left = i - here;
            }
        }
    }
    return shift;
}

double SubpixelFitter::ridge_centre(const cv::Mat& gray, const LinePairModel& m, int line, int thin_px,
                                    int row_step) {
    const int reach = thin_px + 3;
    if (thin_px < 3) return 0.0;
    // Every row first. Where that median shows no pair of edges around the line, again without
    // the rows clipped white across the whole span: under a glare over a washed-out line they
    // are most rows, and flat, they outvote the few where the line's two edges can be seen.
    // (With no such row the second median would be the first.)
    const int span = 2 * reach + 1;
    int clipped_rows = 0;
    double pos = 0;
    if (median_profile(gray, m, line, -reach, reach, row_step, wide_, 0, &clipped_rows) < 8) return 0.0;
    bool found = ridge_pair(reach, thin_px, pos);
    if (!found && clipped_rows > 0) {
        if (median_profile(gray, m, line, -reach, reach, row_step, wide_, span) < 8) return 0.0;
        found = ridge_pair(reach, thin_px, pos);
    }
    if (!found) return 0.0;
    const double shift = pos - reach;
    return std::abs(shift) > 1.0 ? shift : 0.0;
}

bool SubpixelFitter::ridge_pair(int here, int thin_px, double& pos) {
    const int n = static_cast<int>(wide_.size());
    const float gmax = smoothed_gradient();
    if (gmax <= 0) return false;
    auto is_edge = [&](int i) {
        const float a = std::abs(grad_[i]);
        return a >= 0.4f * gmax && a >= std::abs(grad_[i - 1]) && a >= std::abs(grad_[i + 1]);
    };
    float best = 0;
    for (int i = 3; i + 3 < n; ++i) {
        if (!is_edge(i)) continue;
        for (int j = i + 2; j + 3 < n && j - i <= thin_px; ++j) {
            if (!is_edge(j) || (grad_[j] > 0) == (grad_[i] > 0)) continue;
            const float s = std::min(std::abs(grad_[i]), std::abs(grad_[j]));
            if (i - 2 <= here && here <= j + 2 && s > best) {
                best = s;
                pos = 0.5 * (i + j);
            }
            break;  // the nearest opposite edge to the right pairs with i
        }
    }
    return best > 0;
}

double SubpixelFitter::close_rival(const cv::Mat& gray, const LinePairModel& m, int line, const LineEvidence& ev,
                                   int reach_px, int row_step) {
    if (median_profile(gray, m, line, -reach_px, reach_px, row_step, wide_) < 8) return 0.0;
    const int n = static_cast<int>(wide_.size());
    grad_.assign(n, 0.0f);
    for (int i = 1; i + 1 < n; ++i) grad_[i] = 0.5f * (wide_[i + 1] - wide_[i - 1]);
    // The line's own edges lie within its half-width (+2 px) of its feature. A rival must
    // stand well above the profile's ripple (texture the median did not remove).
    const double own_lo = ev.feature_d - ev.half_width - 2.0, own_hi = ev.feature_d + ev.half_width + 2.0;
    col_.resize(n > 4 ? n - 4 : 0);
    for (int i = 2; i + 2 < n; ++i) col_[i - 2] = std::abs(grad_[i]);
    float ripple = 0;
    if (!col_.empty()) {
        std::nth_element(col_.begin(), col_.begin() + col_.size() / 2, col_.end());
        ripple = col_[col_.size() / 2];
    }
    float own = 0, rival = 0;
    for (int i = 2; i + 2 < n; ++i) {
        const double d = i - reach_px;
        if (d >= own_lo && d <= own_hi) own = std::max(own, std::abs(grad_[i]));
    }
    // Relative only (no grey-level floor): well above the ripple and a tenth of the line's own edge.
    const float min_rival = std::max(6.0f * ripple, 0.1f * own);
    for (int i = 2; i + 2 < n; ++i) {
        const double d = i - reach_px;
        const float a = std::abs(grad_[i]);
        if (d >= own_lo && d <= own_hi) continue;
        if (line == kGroove && d > own_hi) continue;  // the groove's own bevel/gap lies to its right
        if (a >= min_rival && a >= std::abs(grad_[i - 1]) && a >= std::abs(grad_[i + 1])) rival = std::max(rival, a);
    }
    return own > 0 ? static_cast<double>(rival) / own : 1.0;
}

void SubpixelFitter::match_rows(const LinePairModel& m, int line, const SubpixelOptions& opt, LineEvidence& ev) {
    const int W = opt.half_window, S = opt.half_window + opt.max_shift, n = 2 * S + 1;
    const auto& T = tmpl_line_[line];
    double tm = 0, tn = 0;
    for (float v : T) tm += v;
    tm /= T.size();
    for (float v : T) tn += (v - tm) * (v - tm);
    if (tn <= 1e-6) return;
    // Per-row match: NCC against the template over shifts, parabolic sub-pixel peak.
    const int rows = prof_rows_;
    const int N = 2 * W + 1;
    float tc[2 * kMaxHalf + 1];
    double tc_sum = 0;
    for (int j = 0; j < N; ++j) {
        const double t = T[static_cast<size_t>(j)] - tm;
        tc[j] = static_cast<float>(t);
        tc_sum += tc[j];
    }
    int r = 0;
    auto& noise = noise_;
    noise.clear();
    const int ns = 2 * opt.max_shift + 1, off = S - W - opt.max_shift;
    constexpr int kSums = 2 * (kMaxHalf + kMaxHalf) + 2;
    double c1[2][kSums], c2[2][kSums], dots[2][2 * kMaxHalf + kShiftBlock];
    float ncc[2 * kMaxHalf + 1];
    double pnv[2 * kMaxHalf + 1], numv[2 * kMaxHalf + 1];
    // One matched row (k: its sums' slot): its best shift, sub-pixel peak, noise, observation.
    auto finish_row = [&](int k, int y, double xl) {
        const int best = ncc_over_shifts(c1[k], c2[k], dots[k], S, W, opt.max_shift, tc_sum, tn, ncc, pnv, numv);
        if (best <= 0 || best >= ns - 1 || ncc[best] < opt.min_ncc) return;
        const double shift = parabolic(ncc, best) - opt.max_shift;
        noise.push_back(match_noise(pnv[best], numv[best], tn, W));
        ++ev.rows_matched;
        obs_.push_back({y - m.y0, xl + shift + ev.feature_d, static_cast<double>(ncc[best]), line});
    };
    // Rows in pairs (their sums together), finished in order.
    int pend_y = -1;
    double pend_xl = 0;
    const float* pend_P = nullptr;
    for (; r < rows; ++r) {
        const int y = prof_y_[static_cast<size_t>(r)];
        const double xl = m.x(line, y);
        const float* P = &prof_[static_cast<size_t>(r) * n];
        if (pend_P == nullptr) {
            pend_y = y;
            pend_xl = xl;
            pend_P = P;
            continue;
        }
        ncc_sums2(pend_P, P, n, off, tc, N, ns, c1[0], c2[0], c1[1], c2[1], dots[0], dots[1]);
        finish_row(0, pend_y, pend_xl);
        finish_row(1, y, xl);
        pend_P = nullptr;
    }
    if (pend_P != nullptr) {
        ncc_sums(pend_P, n, pend_P + off, tc, N, ns, c1[0], c2[0], dots[0]);
        finish_row(0, pend_y, pend_xl);
    }
    if (!noise.empty()) {
        std::nth_element(noise.begin(), noise.begin() + noise.size() / 2, noise.end());
        ev.noise = std::max(0.5, noise[noise.size() / 2]);
    }
}

bool SubpixelFitter::fit_jointly(double h2, LinePairModel& m, const SubpixelOptions& opt) {
    // Robust joint fit: x = a_i (1 + eps t) + beta t + k t^2/(1 + eps t), beta = b - eps xc.
    // Linear in (a0, a1, beta, kk) with kk = k * h2^2 for conditioning. Weak priors keep a
    // line without evidence where the coarser levels put it.
    Eigen::Vector4d p(m.a[0], m.a[1], m.b - m.eps * m.xc, m.k * h2 * h2);
    res_.resize(obs_.size());
    double wsum = 0;
    for (const Obs& o : obs_) wsum += o.w;
    // Each observation's design row once (m does not move during the iterations).
    design_.resize(obs_.size());
    if (opt.fit)
        for (size_t i = 0; i < obs_.size(); ++i) design_[i] = m.design_row(obs_[i].line, obs_[i].t, h2 * h2);
    for (int it = 0; it < (opt.fit ? 4 : 0); ++it) {
        Eigen::Matrix4d A = Eigen::Matrix4d::Zero();
        Eigen::Vector4d rhs = Eigen::Vector4d::Zero();
        const double c = it == 0 ? opt.tukey0 : std::max(2.0, 0.5 * opt.tukey0 / it);  // Tukey scale, px
        for (size_t i = 0; i < obs_.size(); ++i) {
            const Obs& o = obs_[i];
            const Eigen::Vector4d J(design_[i].data());
            const double r = o.x - J.dot(p);
            res_[i] = r;
            const double u = r / c;
            if (std::abs(u) >= 1) continue;
            const double w = o.w * (1 - u * u) * (1 - u * u);
            A += w * J * J.transpose();
            rhs += w * J * o.x;
        }
        const double lam = 1e-4 * std::max(1.0, wsum);
        A(0, 0) += lam; rhs(0) += lam * m.a[0];
        A(1, 1) += lam; rhs(1) += lam * m.a[1];
        A(3, 3) += lam; rhs(3) += lam * m.k * h2 * h2;
        const Eigen::Vector4d np = A.ldlt().solve(rhs);
        if (!np.allFinite()) return false;
        p = np;
    }
    if (opt.fit) {
        m.a[0] = p(0);
        m.a[1] = p(1);
        m.b = p(2) + m.eps * m.xc;
        m.k = p(3) / (h2 * h2);
    }
    return true;
}

void SubpixelFitter::fit_residuals(const LinePairModel& m, double inlier_px, std::array<LineEvidence, 2>& ev) const {
    // Inliers and residuals against the final fit.
    std::array<double, 2> ss{0, 0};
    for (const Obs& o : obs_) {
        const double r = o.x - m.x(o.line, o.t + m.y0);
        if (std::abs(r) <= inlier_px) { ++ev[o.line].rows_inlier; ss[o.line] += r * r; }
    }
    for (int l = 0; l < 2; ++l)
        ev[l].residual_rms = ev[l].rows_inlier ? std::sqrt(ss[l] / ev[l].rows_inlier) : 99.0;
}

bool SubpixelFitter::refine(const cv::Mat& gray, LinePairModel& m, const SubpixelOptions& opt,
                            std::array<LineEvidence, 2>& ev) {
    const int W = opt.half_window;
    obs_.clear();
    // The stack buffers of match_rows().
    if (W < 1 || W > kMaxHalf || opt.max_shift < 1 || opt.max_shift > kMaxHalf) return false;
    for (int line = 0; line < 2; ++line)
        if (build_template(gray, m, line, opt, ev[line])) match_rows(m, line, opt, ev[line]);
    if (obs_.size() < 10) return false;
    if (!fit_jointly(0.5 * gray.rows, m, opt)) return false;
    fit_residuals(m, opt.inlier_px, ev);
    return true;
}

}  // namespace seamtrack::vision
