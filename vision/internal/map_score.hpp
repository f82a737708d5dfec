// The MAP objective for the two offsets (paper eqs 10-12):
//   prior      p(o1, o2) = exp(-(o2 - o1 - mu)^2 / sigma^2)           (spacing)
//   likelihood sum over edge pixels near each line of
//              amplitude * S(D) * |cos theta|,  S(D) = exp(-D^2/10), 0 beyond R
// D is the horizontal distance of a pixel to the line (level pixels), theta the
// angle between its gradient and the line normal.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "vision/internal/edge_image.hpp"
#include "vision/line_model.hpp"

namespace seamtrack::vision {

inline double spacing_log_prior(double o1, double o2, double mu, double sigma) {
    const double d = (o2 - o1 - mu) / sigma;
    return -d * d;
}

// Weight of one edge pixel against a line of slope `s` (dx/dy) at its row: |cos theta|^2,
// gated at 30 degrees, with the amplitude clipped so saturated glare does not dominate.
// (Inline: the refits and the profiles call it per pixel.) edge_weight_norm: the same with
// sqrt(1 + s^2) given (`norm`), for a caller whose s is the same for many pixels.
inline float edge_weight_norm(const EdgePixel& p, double s, double norm, float amp_cap) {
    // Line normal for x - s y = const is (1, -s)/sqrt(1 + s^2).
    const double c = (p.gx - s * p.gy) / (static_cast<double>(p.amp) * norm + 1e-9);
    const double c2 = c * c;
    if (c2 < 0.75) return 0.0f;  // more than 30 degrees off the line direction
    return static_cast<float>(std::min(p.amp, amp_cap) * c2);
}
inline float edge_weight(const EdgePixel& p, double s, float amp_cap) {
    return edge_weight_norm(p, s, std::sqrt(1.0 + s * s), amp_cap);
}

// Likelihood of every offset a at once for fixed shared terms (b, k): each edge
// pixel votes at the offset its line would have, spread by S(D). Level pixels
// are `1/scale` full-resolution pixels; bins are one level pixel wide.
class OffsetProfile {
public:
    void build(const EdgeImage& edges, const LinePairModel& shape, double a_min, double a_max, double R_level,
               float amp_cap);
    // p[0] over [a_min[0], a_max[0]] and p[1] over [a_min[1], a_max[1]], both with `shape`, in
    // one pass over the edges: what two build() calls give, each pixel's offset and weight
    // computed once.
    static void build_pair(const EdgeImage& edges, const LinePairModel& shape, const std::array<double, 2>& a_min,
                           const std::array<double, 2>& a_max, double R_level, float amp_cap,
                           std::array<OffsetProfile, 2>& p);
    // Linear interpolation, full-resolution offset (inline: the Tabu objective's inner call).
    double at(double a) const { return interpolate(v_, a); }
    // log1p(value / scale) per bin (log_table), interpolated as at() interpolates the values:
    // the Tabu objectives' log-likelihood, one log1p per bin instead of two per evaluation.
    void log_table(double scale);
    double log_at(double a) const { return interpolate(lv_, a); }
    // Each bin's rise over the median of the bins within +-half_bins (its local background):
    // a line is a narrow peak, texture and a glare's flank a broad level (prominence()).
    void build_prominence(int half_bins);
    const std::vector<double>& prominence() const { return pv_; }
    double prominence_mad() const { return prom_mad_; }
    // log1p(prominence / scale) per bin into the log table.
    void prominence_log_table(double scale);
    double bin_width() const { return bin_; }
    double a_min() const { return a_min_; }
    const std::vector<double>& values() const { return v_; }
    double noise_floor() const { return floor_; }  // median bin value

private:
    // (a - a_min) / bin: a multiplication when bin is a power of two (the pyramid levels'
    // 2 and 4), which gives the same double as the division.
    double bin_pos(double a) const { return inv_exact_ ? (a - a_min_) * inv_bin_ : (a - a_min_) / bin_; }
    // Per-bin values `t` (v_ or lv_) at offset a: linear between bins, the end bins beyond.
    double interpolate(const std::vector<double>& t, double a) const {
        const double fb = bin_pos(a);
        if (fb <= 0) return t.front();
        const size_t i = static_cast<size_t>(fb);
        if (i + 1 >= t.size()) return t.back();
        const double f = fb - static_cast<double>(i);
        return t[i] * (1 - f) + t[i + 1] * f;
    }
    void reset(const EdgeImage& edges, double a_min, double a_max);
    void fill_log_table(const std::vector<double>& values, double scale);  // lv_ from values
    void add(double a, float w, int R, double R_level);
    // Whether add(a, ...) with this R changes any bin.
    bool reaches(double a, int R) const;
#if defined(__SSE2__)
    int reach_mask(__m128d a, int R) const;  // reaches() of both lanes, bits 0 and 1
#endif
    void finish();

    std::vector<double> v_;
    std::vector<double> tmp_;
    std::vector<double> lv_;
    std::vector<double> pv_;
    std::vector<double> win_, leave_, enter_;  // build_prominence(): the sliding window
    struct OffsetWeight { double a; float w; };
    std::vector<OffsetWeight> aw_;  // build(): the pixels' offsets and weights
    // build_pair(): a pixel whose offset reaches a profile (in: bit 0 the first, bit 1 the second).
    struct Candidate { double a, s0; std::uint32_t i, in; };
    std::vector<Candidate> cand_;
    double a_min_ = 0, bin_ = 1, inv_bin_ = 1;
    bool inv_exact_ = true;
    double floor_ = 0;
    double prom_mad_ = 0;
};

// Eq 11 evaluated pixel by pixel near one line (used at the finer levels, where
// b and k are fixed from the coarser level and only pixels within R matter).
double line_likelihood(const EdgeImage& edges, const LinePairModel& m, int line, double R_level, float amp_cap);

}  // namespace seamtrack::vision
