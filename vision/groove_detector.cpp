#include "vision/groove_detector.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include <Eigen/Dense>
#include <opencv2/imgproc.hpp>

#include "vision/confidence_model.hpp"
#include "vision/internal/arht.hpp"
#include "vision/internal/edge_image.hpp"
#include "vision/internal/map_score.hpp"
#include "vision/internal/subpixel_fit.hpp"
#include "vision/internal/tabu_search.hpp"
#include "vision/plate_quantities.hpp"
#include "vision/random.hpp"

namespace seamtrack::vision {

namespace {

// Tracking (a prediction within a pixel or two) reads the 1/2-level amplitude histogram
// every 4th row (detection too, since issue 13's fifth step), and its sub-pixel fit and
// line-aligned medians every 4th full-resolution row at 768x576 (detection: the precise
// pass every row, the medians every 8th), still over a hundred rows for the fit. The CI
// sweep's tracking figures moved by at most 0.001 (docs/performance.md).
constexpr int kTrackHistRowStep = 4;
constexpr int kTrackRowSparsity = 2;

double smoothstep(double e0, double e1, double x) {
    const double t = std::clamp((x - e0) / (e1 - e0), 0.0, 1.0);
    return t * t * (3 - 2 * t);
}

}  // namespace

struct GrooveDetector::Impl {
    DetectorConfig cfg;
    cv::Mat half, quarter;
    EdgeImage e4, e2;
    Arht arht;
    OffsetProfile profile;
    std::array<OffsetProfile, 2> prof2;
    SubpixelFitter fitter;
    std::vector<std::array<double, 2>> tabu_scratch;
    std::vector<int> peaks;
    Rng rng;

    double y0 = 0, mu_px = 0, sigma_px = 1, torch_row = 0;
    // The widest line, edge to edge, in pixels where the plate is nearest (widest in the
    // image), plus one for the edges' sub-pixel placement (DetectorConfig::max_line_width_mm).
    int max_line_px = 0;
    // The offset profile's noise floor of this frame's detection (search_and_verify).
    double profile_fl = 0;

    explicit Impl(const DetectorConfig& c) : cfg(c) {
        y0 = 0.5 * (cfg.camera.height - 1);
        mu_px = cfg.line_spacing_mm / cfg.camera.mm_per_px(y0);
        sigma_px = std::max(3.0, cfg.spacing_sigma_rel * mu_px);
        torch_row = cfg.torch_row >= 0 ? cfg.torch_row : cfg.camera.height - 1;
        const double near_mm_px = std::min(cfg.camera.mm_per_px(0), cfg.camera.mm_per_px(cfg.camera.height - 1));
        max_line_px = static_cast<int>(std::ceil(std::max(0.0, cfg.max_line_width_mm) / near_mm_px)) + 1;
        tabu_scratch.reserve(64);
        peaks.reserve(64);
    }

    // Horizontal spacing of the pair at y0 for a given shared slope.
    double spacing_for(const LinePairModel& m) const { return mu_px * std::sqrt(1.0 + m.b * m.b); }

    // Least-squares refit of (a0, a1, b, k) to edge pixels near each line (level 1/2).
    // Rows farther than half_span from y0 are left out (a fit that grows from the centre,
    // where the offsets were searched, outwards: a wrong bend is corrected before it is trusted).
    void refit_from_edges(const EdgeImage& e, LinePairModel& m, double R_full, float cap,
                          double half_span = 1e9) const {
        const double h2 = 0.5 * cfg.camera.height;
        Eigen::Matrix4d A = Eigen::Matrix4d::Zero();
        Eigen::Vector4d rhs = Eigen::Vector4d::Zero();
        double wsum = 0;
        const auto& px = e.pixels();
        const auto& rs = e.row_start();
        // The rows' terms of LinePairModel::x(), slope() and design_row() that do not depend
        // on the line (the same expressions, so the same doubles), once per row for both lines.
        refit_rows.clear();
        const double bend_scale = h2 * h2;
        for (size_t r = 0; r + 1 < rs.size(); ++r) {
            if (rs[r] == rs[r + 1]) continue;
            const double y = px[rs[r]].y;
            if (std::abs(y - m.y0) > half_span) continue;
            const double t = y - m.y0, d = 1.0 + m.eps * t;
            refit_rows.push_back({rs[r], rs[r + 1], t, m.k * t * t / (1.0 + m.eps * t),
                                  m.k * t * (2.0 + m.eps * t) / (d * d), d, t * t / d / bend_scale});
        }
        for (int line = 0; line < 2; ++line) {
            const double a = m.a[line], bl = m.b + m.eps * (a - m.xc);
            for (const RefitRow& rr : refit_rows) {
                const double xl = a + bl * rr.t + rr.bend;  // m.x(line, y)
                const auto end = px.begin() + rr.end;
                auto first = std::lower_bound(px.begin() + rr.begin, end, xl - R_full,
                                              [](const EdgePixel& p, double v) { return p.x < v; });
                if (first == end || first->x > xl + R_full) continue;  // no pixel near the line
                // The slope and the design row depend on the line and the row only.
                const double s = bl + rr.slope_bend, norm = std::sqrt(1.0 + s * s);  // m.slope(line, y)
                const Eigen::Vector4d J(line == 0 ? rr.d : 0.0, line == 1 ? rr.d : 0.0, rr.t, rr.design_bend);
                for (auto it = first; it != end && it->x <= xl + R_full; ++it) {
                    const double w = edge_weight_norm(*it, s, norm, cap);
                    if (w <= 0) continue;
                    A += w * J * J.transpose();
                    rhs += w * J * it->x;
                    wsum += w;
                }
            }
        }
        if (wsum <= 0) return;
        const double lam = 1e-4 * wsum;
        A(0, 0) += lam; rhs(0) += lam * m.a[0];
        A(1, 1) += lam; rhs(1) += lam * m.a[1];
        A(2, 2) += lam; rhs(2) += lam * (m.b - m.eps * m.xc);
        A(3, 3) += lam; rhs(3) += lam * m.k * h2 * h2;
        const Eigen::Vector4d p = A.ldlt().solve(rhs);
        if (!p.allFinite()) return;
        m.a[0] = p(0);
        m.a[1] = p(1);
        m.b = p(2) + m.eps * m.xc;
        m.k = p(3) / (h2 * h2);
    }

    // refit_from_edges(): per row with pixels, its pixels and the model's line-independent terms.
    struct RefitRow {
        std::uint32_t begin, end;
        double t, bend, slope_bend, d, design_bend;
    };
    mutable std::vector<RefitRow> refit_rows;

    Measurement detect(const cv::Mat& gray, std::uint64_t frame_id, const std::optional<SearchPrior>& prior);
    // The stages of detect() without a prior, in its order. The 1/4 level and its edges (e4).
    void quarter_edges();
    // The shared terms (b, k) of `m` from the ARHT on the 1/4-level edges (half_level: the
    // 1/2-level edges); false when there is no coherent line evidence.
    bool vote_shared_terms(LinePairModel& m, bool half_level);
    // From the shared terms of `m`: the offset profile, its peaks, the Tabu searches and the
    // verification of the hypotheses; `out` when nothing is found.
    Measurement search_and_verify(const cv::Mat& gray, const LinePairModel& m, const Measurement& out);
    // peaks: the strongest peaks of the offset profile above `fl`; false when there are none.
    bool find_profile_peaks(double fl);
    // hypotheses: MAP Tabu searches over the two offsets from the peaks (mu: prior spacing),
    // on the profile's prominence (build_prominence() first; prominence_fl: its noise).
    void search_offsets(double mu, double prominence_fl);
    // hypotheses: only the distinct local optima, best first, at most kMaxHypotheses.
    void keep_distinct_hypotheses();
    // The best-supported of the hypotheses verified at full resolution; `out` when none is found.
    Measurement verify_hypotheses(const cv::Mat& gray, const LinePairModel& m, float cap, double fl,
                                  const Measurement& out);
    bool prepare(const cv::Mat& gray, std::uint64_t frame_id, const LinePairModel* around, double margin_px);
    // Returns the groove's offset before the groove-complex step moved it left (none when it
    // did not move).
    std::optional<double> coarse_post(LinePairModel& m, std::array<double, 2>& ambiguity, float cap, double fl) const;
    // near_peak: the line's own value is the profile's highest within two bins of it (a
    // position from the full-resolution step, not from a search of the profile).
    double line_ambiguity(const LinePairModel& m, int line, double fl, bool near_peak = false) const;
    // hold: assess the given model as it is (no search, no refit).
    Measurement finish(const cv::Mat& gray, LinePairModel m, std::array<double, 2> ambiguity,
                       const std::optional<SearchPrior>& prior, Measurement out, bool hold = false);
    // The stages of finish(), in its order.
    void half_level_search(LinePairModel& m, const std::optional<SearchPrior>& prior);
    // What recentre_lines() did to the groove: how far it moved it onto its facing edge (0: not
    // moved there), and a barely seen edge left of it that may be its bevel's facing edge
    // (DetectorConfig::weak_facing_edge): the groove's offset there.
    struct Recentred {
        double facing_shift = 0;
        std::optional<double> weak_facing_a;
    };
    Recentred recentre_lines(const cv::Mat& gray, LinePairModel& m, const std::optional<SearchPrior>& prior,
                             const SubpixelOptions& so, int median_step);
    bool refine_full(const cv::Mat& gray, LinePairModel& m, const std::optional<SearchPrior>& prior,
                     SubpixelOptions& so, int row_base, std::array<LineEvidence, 2>& ev);
    void assess_lines(const cv::Mat& gray, const LinePairModel& m, const std::array<LineEvidence, 2>& ev,
                      const std::array<double, 2>& ambiguity, const std::optional<SearchPrior>& prior, int half_window,
                      int median_step, Measurement& out);
    void set_plate_quantities(const LinePairModel& m, Measurement& out) const;

    static constexpr double kR4 = 3.0;          // level px at 1/4: S(D) is negligible beyond
    // Half the window (mm on the plate) of the offset profile's local background: wider than
    // a line's structure (a groove with its kerf) so that a line's own peaks stay above it.
    static constexpr double kBackgroundHalfMm = 10.0;
    static constexpr size_t kMaxHypotheses = 3;  // coarse pairs verified at full resolution at most
    // A frame-wide result whose better line is below this is searched again on shared terms
    // voted at 1/2 (detect()). At 0.5 (every unsure result) the second vote also reached
    // frames with a line nearly sure, and made a bevel's far edge sure on sequence 206 of the
    // sweep (docs/accuracy-status.md, fifth session).
    static constexpr double kRevoteBelow = 0.2;
    std::vector<TabuResult> hypotheses;
    bool prepared = false;
    std::uint64_t prepared_frame = 0;
    std::vector<std::pair<int, int>> bands;
};

Measurement GrooveDetector::Impl::detect(const cv::Mat& gray, std::uint64_t frame_id,
                                         const std::optional<SearchPrior>& prior) {
    Measurement out;
    out.frame_id = frame_id;
    out.torch_row = torch_row;
    const CameraGeometry& cam = cfg.camera;
    if (!(prepared && prepared_frame == frame_id) && !prepare(gray, frame_id, nullptr, 0)) return out;
    prepared = false;
    rng.reseed(cfg.seed, frame_id);

    LinePairModel m = LinePairModel::for_geometry(cam, y0);
    if (prior) return finish(gray, prior->model, {0.0, 0.0}, prior, out);

    // ---- Level 1/4: ARHT for the shared terms, then MAP Tabu over the offsets. ----
    // A line about a pixel wide is sub-pixel at 1/4, and under motion blur, rust or a flame
    // its edges drown in the texture there: the vote finds no cluster. Then the shared terms
    // are voted on the 1/2-level edges (4-5x the pixels, only on such frames).
    quarter_edges();
    if (!vote_shared_terms(m, false)) {
        if (!vote_shared_terms(m, true)) return out;  // no coherent line evidence
        return search_and_verify(gray, m, out);
    }
    Measurement r = search_and_verify(gray, m, out);
    // The 1/4-level vote is taken by the strongest coherent structure: where a band of grinding
    // streaks or a slanted scratch field outvotes two thin lines, it gives the shared terms of
    // the streaks, and no offset search under them finds the lines. Where neither line of the
    // result is even half way to sure (kRevoteBelow), the shared terms are voted again on the
    // 1/2-level edges (the thin lines stand out there, as for the offset profile) and searched
    // again; the better result by the rank verify_hypotheses uses (the lower confidence) is
    // kept. A result with a line near sure is kept as it is: its shared terms are that line's.
    if (std::max(r.confidence[0], r.confidence[1]) < kRevoteBelow) {
        LinePairModel mh = LinePairModel::for_geometry(cam, y0);
        if (vote_shared_terms(mh, true)) {
            const Measurement rh = search_and_verify(gray, mh, out);
            if (pair_rank(rh) > pair_rank(r)) r = rh;
        }
    }
    return r;
}

void GrooveDetector::Impl::quarter_edges() {
    cv::resize(half, quarter, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
    EdgeOptions eo4;
    eo4.ksize = 5;
    e4.compute(quarter, 0.25, eo4);
}

bool GrooveDetector::Impl::vote_shared_terms(LinePairModel& m, bool half_level) {
    const CameraGeometry& cam = cfg.camera;
    const ArhtResult ar = half_level ? arht.run(e2.pixels(), m, cam.height, half.rows, rng, ArhtOptions{})
                                     : arht.run(e4.pixels(), m, cam.height, quarter.rows, rng, ArhtOptions{});
    if (!ar.ok) return false;
    m.b = ar.b;
    m.k = ar.k;
    return true;
}

Measurement GrooveDetector::Impl::search_and_verify(const cv::Mat& gray, const LinePairModel& m,
                                                    const Measurement& out) {
    const double W = cfg.camera.width;
    const float cap = 1.5f * e4.threshold();
    // The offset profile from the 1/2-level edges: a thin scribed line is sub-pixel at 1/4,
    // where its two edges blur into texture; at 1/2 it still stands out (same cost: one
    // pass over the edge list).
    profile.build(e2, m, -0.25 * W, 1.25 * W, kR4, 1.5f * e2.threshold());
    const double fl = std::max(1e-3, profile.noise_floor()) + 1e-3 * cap;
    profile_fl = fl;
    // The offset search weighs each offset by its rise over the local background (docs/
    // algorithm.md section 5): a line is a peak a few bins wide, while rust, scratches or a
    // glare's soft flank raise the profile over a wide stretch. Against a global floor, a line
    // seen on a quarter of its rows (the rest inside a clipped glare) lost to a textured stretch
    // elsewhere and was placed where the spacing prior alone put it.
    profile.build_prominence(std::max(3, static_cast<int>(std::lround(
                                             kBackgroundHalfMm / cfg.camera.mm_per_px(y0) / profile.bin_width()))));
    if (!find_profile_peaks(fl)) return out;
    search_offsets(spacing_for(m), std::max(1e-3, profile.prominence_mad()) + 1e-3 * cap);
    keep_distinct_hypotheses();
    return verify_hypotheses(gray, m, cap, fl, out);
}

bool GrooveDetector::Impl::find_profile_peaks(double fl) {
    // Starting points: the strongest profile peaks as either line.
    const auto& v = profile.values();
    peaks.clear();
    for (int i = 1; i + 1 < static_cast<int>(v.size()); ++i)
        if (v[i] > v[i - 1] && v[i] >= v[i + 1] && v[i] > fl) peaks.push_back(i);
    // Ranked by their rise over the local background, as the search weighs them.
    const auto& pv = profile.prominence();
    std::sort(peaks.begin(), peaks.end(), [&](int a, int b) { return pv[a] > pv[b]; });
    // Distinct places: a peak within 6% of the spacing of a stronger one is the same
    // structure (a band of grinding streaks or parallel scratches has many peaks, and
    // would take every starting point).
    const double sep_bins = std::max(3.0, 0.06 * mu_px / profile.bin_width());
    std::size_t kept = 0;
    for (std::size_t i = 0; i < peaks.size() && kept < 6; ++i) {
        bool near = false;
        for (std::size_t j = 0; j < kept && !near; ++j) near = std::abs(peaks[i] - peaks[j]) < sep_bins;
        if (!near) peaks[kept++] = peaks[i];
    }
    peaks.resize(kept);
    return !peaks.empty();
}

void GrooveDetector::Impl::search_offsets(double mu, double prominence_fl) {
    const double W = cfg.camera.width;
    // log1p(prominence / its noise) from a per-bin table, interpolated between bins (the
    // profile's own bins: no resolution is lost, and no log1p per evaluation). The profile's
    // own floor still decides which peaks may be starting points (find_profile_peaks).
    profile.prominence_log_table(prominence_fl);
    auto E = [&](const std::array<double, 2>& o) {
        if (o[1] - o[0] < 0.4 * mu) return -1e9;
        return profile.log_at(o[0]) + profile.log_at(o[1]) + spacing_log_prior(o[0], o[1], mu, sigma_px);
    };
    TabuOptions to;
    to.step0 = 0.5 * sigma_px;
    // Converged at a step of one bin (2 px of the 1/2-level edges' profile): the 1/2-level
    // search that follows refines each offset within +-8 px.
    to.min_step = profile.bin_width();
    to.tabu_radius = profile.bin_width();
    hypotheses.clear();
    auto search_from = [&](const std::array<double, 2>& st) {
        hypotheses.push_back(
            tabu_maximize(E, st, {-0.25 * W, -0.25 * W}, {1.25 * W, 1.25 * W}, to, rng, tabu_scratch));
    };
    // The four strongest peaks as either line, the other at the prior spacing...
    for (size_t i = 0; i < std::min<size_t>(peaks.size(), 4); ++i) {
        const double a = profile.a_min() + peaks[i] * profile.bin_width();
        search_from({a, a + mu});
        search_from({a - mu, a});
    }
    // ...and every pair of strong peaks the prior allows (the real spacing may be well off mu:
    // a local search from a + mu need not reach the other line).
    for (size_t i = 0; i < peaks.size(); ++i)
        for (size_t j = 0; j < peaks.size(); ++j) {
            const double a = profile.a_min() + peaks[i] * profile.bin_width();
            const double b = profile.a_min() + peaks[j] * profile.bin_width();
            if (b - a > 0.4 * mu && std::abs(b - a - mu) <= 3.0 * sigma_px) search_from({a, b});
        }
}

void GrooveDetector::Impl::keep_distinct_hypotheses() {
    // Distinct local optima, best first.
    std::sort(hypotheses.begin(), hypotheses.end(),
              [](const TabuResult& a, const TabuResult& b) { return a.best_value > b.best_value; });
    const double sep = 3.0 * profile.bin_width();
    size_t kept = 0;
    for (size_t i = 0; i < hypotheses.size(); ++i) {
        bool dup = false;
        for (size_t j = 0; j < kept && !dup; ++j)
            dup = std::abs(hypotheses[i].best[0] - hypotheses[j].best[0]) < sep &&
                  std::abs(hypotheses[i].best[1] - hypotheses[j].best[1]) < sep;
        if (!dup) hypotheses[kept++] = hypotheses[i];
    }
    hypotheses.resize(std::min<size_t>(kept, kMaxHypotheses));
}

namespace {
// Ranks verified hypotheses by their lower calibrated confidence. Where neither asserts and
// the two are within `tie` (DetectorConfig::withheld_tie), the probabilities sit in the
// withheld model's cap region, which weighs coverage and the partner's evidence and hardly
// the line's own contrast: there the pair whose weaker line is better seen by the gate
// (Measurement::support: coverage, contrast over noise, fit, length) wins.
bool better_hypothesis(const Measurement& r, double score, const Measurement& best, double best_score, double tie) {
    if (tie > 0 && r.found && best.found && score < kGateAsserts && best_score < kGateAsserts &&
        std::abs(score - best_score) <= tie) {
        const double sr = min_support(r), sb = min_support(best);
        if (std::abs(sr - sb) > 0.05) return sr > sb;
    }
    return score > best_score;
}
}  // namespace

Measurement GrooveDetector::Impl::verify_hypotheses(const cv::Mat& gray, const LinePairModel& m, float cap, double fl,
                                                    const Measurement& out) {
    // The MAP winner is verified at full resolution; when its evidence is poor (a bright
    // scratch or rust edge can outscore a worn line at 1/4), the runners-up are verified
    // too and the best-supported pair is kept.
    Measurement best;
    double best_score = -1;
    // Keeps `r` when it ranks above the best so far; returns it.
    auto consider = [&](const Measurement& r) -> const Measurement& {
        const double score = r.found ? std::min(r.confidence[0], r.confidence[1]) : -0.5;
        if (better_hypothesis(r, score, best, best_score, cfg.withheld_tie)) {
            best = r;
            best_score = score;
        }
        return r;
    };
    for (const TabuResult& h : hypotheses) {
        LinePairModel mh = m;
        mh.a = h.best;
        std::array<double, 2> ambiguity{0, 0};
        const std::optional<double> unmoved = coarse_post(mh, ambiguity, cap, fl);
        const Measurement r = consider(finish(gray, mh, ambiguity, std::nullopt, out));
        // The groove-complex step moved the groove onto what the full-resolution gate does not
        // see as a line at all (a grinding streak in front of a bevel, where the prior likes the
        // groove better): the pair as the search placed it is verified too.
        if (unmoved && best_score < 0.5 && r.found && r.support[kGroove] < cfg.verify_unmoved_below_support) {
            mh.a[kGroove] = *unmoved;
            for (int line = 0; line < 2; ++line) ambiguity[line] = line_ambiguity(mh, line, fl);
            consider(finish(gray, mh, ambiguity, std::nullopt, out));
        }
        if (best_score >= 0.5) break;
    }
    return best_score > -1 ? best : out;
}

// After the 1/4-level search: refit, groove-complex check and ambiguity for one hypothesis.
std::optional<double> GrooveDetector::Impl::coarse_post(LinePairModel& m, std::array<double, 2>& ambiguity, float cap,
                                                        double fl) const {
    const CameraGeometry& cam = cfg.camera;
    const double R4 = kR4;
    // Pull the shared terms onto the pixels of both lines (the ARHT vote is coarse).
    // Grown from the centre rows outwards, so a bend that the ARHT got wrong (flame, sparks,
    // glare edges) is corrected where the offsets are right before the ends are used.
    const double H = cam.height;
    refit_from_edges(e4, m, 10.0, cap, 0.2 * H);
    refit_from_edges(e4, m, 10.0, cap, 0.35 * H);
    refit_from_edges(e4, m, 10.0, cap);
    refit_from_edges(e4, m, 7.0, cap);
    // The groove's truth is the edge of its structure facing the calibration line: a
    // bevel edge left of a darker gap. Move to the leftmost coherent edge of the groove
    // complex (within a few mm) that carries a fair share of the chosen peak's evidence.
    const double bin = profile.bin_width();
    // (10 mm at this coarse level: further, a glare's soft flank beside a hidden groove
    // passes for a bevel edge; the full-resolution facing-edge step reaches max_bevel_width_mm.)
    const double complex_px = std::min(10.0 / cam.mm_per_px(y0), 0.35 * (m.a[1] - m.a[0]));
    const double peak_g = profile.at(m.a[1]) - fl;
    std::optional<double> unmoved;
    for (double a = m.a[1] - complex_px; a < m.a[1] - 2 * R4 * bin; a += bin) {
        const double va = profile.at(a);
        // ...and that the spacing prior likes at least as well (a bevel edge is where the
        // nominal spacing puts the groove; a rust edge further left is not).
        const double mu0 = spacing_for(m);
        if (std::abs(a - m.a[0] - mu0) > std::abs(m.a[1] - m.a[0] - mu0) + 0.25 * sigma_px) continue;
        if (va - fl >= 0.3 * peak_g && va >= profile.at(a - bin) && va >= profile.at(a + bin)) {
            unmoved = m.a[1];
            m.a[1] = a;
            break;
        }
    }
    for (int line = 0; line < 2; ++line) ambiguity[line] = line_ambiguity(m, line, fl);
    return unmoved;
}

// Ambiguity of one line on the offset profile: the best rival peak where the prior would
// also accept the line, over the line's own peak, excluding the line's own other edge (a
// wide line has two peaks, one per edge, either side of where the coarse level sits) and
// the groove's own band to its right (a bevel's far edge, bright bevel to dark kerf, is no
// rival of its facing edge).
double GrooveDetector::Impl::line_ambiguity(const LinePairModel& m, int line, double fl, bool near_peak) const {
    const CameraGeometry& cam = cfg.camera;
    const double bin = profile.bin_width();
    const double mu = spacing_for(m);
    const double own_reach = std::max(2 * kR4 * bin, static_cast<double>(max_line_px));
    const double own_band_px = std::min(std::max(10.0, cfg.max_bevel_width_mm) / cam.mm_per_px(y0), 0.35 * (m.a[1] - m.a[0]));
    double own = profile.at(m.a[line]) - fl;
    if (near_peak)
        for (double a = m.a[line] - 2 * bin; a <= m.a[line] + 2 * bin; a += bin) own = std::max(own, profile.at(a) - fl);
    double rival = 0;
    for (double a = m.a[line] - 2.5 * sigma_px; a <= m.a[line] + 2.5 * sigma_px; a += bin) {
        const double d = a - m.a[line];
        if (std::abs(d) <= own_reach) continue;
        if (line == kGroove && d > 0 && d <= own_band_px + 2 * kR4 * bin) continue;
        if (line == kCalibration && std::abs(a - (m.a[1] - mu)) > 2.5 * sigma_px) continue;
        rival = std::max(rival, profile.at(a) - fl);
    }
    return own > 0 ? rival / own : 1.0;
}

// Levels 1/2 and full for one hypothesis, then confidence and plate quantities.
Measurement GrooveDetector::Impl::finish(const cv::Mat& gray, LinePairModel m, std::array<double, 2> ambiguity,
                                         const std::optional<SearchPrior>& prior, Measurement out, bool hold) {
    const CameraGeometry& cam = cfg.camera;
    if (!hold) half_level_search(m, prior);

    // ---- Full resolution: sub-pixel placement where each line really is. ----
    SubpixelOptions so;
    so.half_window = std::clamp(static_cast<int>(std::lround(1.2 / cam.mm_per_px(y0))), 5, 16);
    so.max_line_px = max_line_px;
    so.wide_second_look = cfg.wide_second_look;
    // Every row matters for the final fit; the first pass only re-centres, so it may skip rows.
    // Tracking reads every other row of what a detection reads: the prediction is close,
    // and the fit and the medians still see well over a hundred rows.
    const int row_unit = std::max(1, static_cast<int>(std::lround(cam.height / 480.0)));
    const int row_base = row_unit * (prior && prior->single_pass ? kTrackRowSparsity : 1);
    // The line-aligned medians (facing edge, ridge centre, close rivals) read every 4th row
    // at 480-576 rows while tracking (120-144 rows) and every 8th when detecting (60-72
    // rows, still plenty for a median across rows: the CI sweep moved by at most 0.002,
    // docs/performance.md).
    const int median_step = (prior ? 2 : 4) * kTrackRowSparsity * row_unit;
    std::array<LineEvidence, 2> ev;
    Recentred rc;
    if (hold) {
        so.row_step = row_base;
        so.fit = false;
        if (!fitter.refine(gray, m, so, ev)) return out;
    } else {
        // The groove moved left onto its bevel's facing edge: its ambiguity is that of the
        // edge where it is now (the profile's peak there), not of the far edge it left.
        rc = recentre_lines(gray, m, prior, so, median_step);
        if (rc.facing_shift < 0) ambiguity[kGroove] = line_ambiguity(m, kGroove, profile_fl, true);
        // Which of the two is the groove, the strong edge or the barely seen one left of it
        // where a bevel's facing edge would be, one frame cannot tell: as ambiguous as a
        // rival as strong as the line itself.
        if (rc.weak_facing_a) ambiguity[kGroove] = std::max(ambiguity[kGroove], 1.0);
        if (!refine_full(gray, m, prior, so, row_base, ev)) return out;
    }

    assess_lines(gray, m, ev, ambiguity, prior, so.half_window, median_step, out);
    if (rc.weak_facing_a) out.groove_alternative_px = *rc.weak_facing_a - m.a[1];
    set_plate_quantities(m, out);
    return out;
}

// ---- Level 1/2: Tabu around the coarse offsets with the per-pixel likelihood (eq 11). ----
void GrooveDetector::Impl::half_level_search(LinePairModel& m, const std::optional<SearchPrior>& prior) {
    const float cap = 4.0f * e2.threshold();
    const double R2 = 3.0;
    const double mu = spacing_for(m);
    const double range = prior ? prior->offset_range_px : 8.0;
    // Eq 11 for each line as a function of its offset, precomputed once over the search
    // range (exactly the per-pixel sum of line_likelihood, binned at one level pixel).
    OffsetProfile::build_pair(e2, m, {m.a[0] - range - 8, m.a[1] - range - 8}, {m.a[0] + range + 8, m.a[1] + range + 8},
                              R2, cap, prof2);
    prof2[0].log_table(1.0);
    prof2[1].log_table(1.0);
    auto E = [&](const std::array<double, 2>& o) {
        return prof2[0].log_at(o[0]) + prof2[1].log_at(o[1]) + spacing_log_prior(o[0], o[1], mu, sigma_px);
    };
    TabuOptions to;
    to.step0 = 0.5 * range;
    to.min_step = 0.5;
    to.max_iterations = 30;
    to.neighbours = 8;
    to.tabu_radius = 0.5;
    const TabuResult r = tabu_maximize(E, m.a, {m.a[0] - range, m.a[1] - range},
                                       {m.a[0] + range, m.a[1] + range}, to, rng, tabu_scratch);
    m.a = r.best;
    // Windows wide enough for both edges of a thin line (a window that clips one edge
    // would pull the fit onto the other). A tracked prior is already within a pixel or
    // two: there the refit would only let a strong neighbour (a parallel scratch) pull.
    if (!prior) {
        refit_from_edges(e2, m, 6.0, cap);
        refit_from_edges(e2, m, 5.0, cap);
    }
}

// Full resolution, before the fit: move each line onto its truth where the coarse levels
// see only edges (the bevel's facing edge, a wide line's centre).
GrooveDetector::Impl::Recentred GrooveDetector::Impl::recentre_lines(const cv::Mat& gray, LinePairModel& m,
                                                                     const std::optional<SearchPrior>& prior,
                                                                     const SubpixelOptions& so, int median_step) {
    const CameraGeometry& cam = cfg.camera;
    Recentred rc;
    if (!prior) {
        // Bevel groove: the coarse levels may have locked onto the darker gap beside the
        // bevel; the truth is the bevel's edge facing the calibration line. (A tracked
        // prior already sits on that edge.)
        const double mu0 = spacing_for(m);
        const int left = std::max(
            0, static_cast<int>(std::min(cfg.max_bevel_width_mm / cam.mm_per_px(y0), 0.35 * (m.a[1] - m.a[0]))));
        double weak = 0;
        const double shift =
            fitter.groove_facing_edge(gray, m, left, std::max(so.half_window, so.max_line_px + 3), so.max_line_px,
                                      median_step, cfg.weak_facing_edge ? &weak : nullptr);
        // Spacing sanity only: the calibration offset itself may still be wrong at this point.
        if (shift != 0 && std::abs(m.a[1] + shift - m.a[0] - mu0) <= 2.0 * sigma_px) {
            m.a[1] += shift;
            rc.facing_shift = shift;
        }
        // A barely seen edge further left where the prior would accept the groove: this
        // may be a bevel's far edge or kerf, and the facing edge, the truth, that one.
        if (weak != 0 && std::abs(m.a[1] + weak - rc.facing_shift - m.a[0] - mu0) <= 2.0 * sigma_px)
            rc.weak_facing_a = m.a[1] + weak - rc.facing_shift;
    }
    // A line wider than the template (an engraved groove, a wide scribed line): the
    // coarse levels, which see edges, may sit on one of its edges; its centre is the
    // truth. (Detecting, the groove was placed by its facing edge above.) The spacing it
    // leaves is checked against the prior's when detecting; with a search prior (tracking,
    // or a waiting pair searched for again), against that pair's own (a plate 13% under its
    // prior, seen at a 19 degree pitch, is 20% under it at the middle row, and a groove
    // found on its edge there stayed on it).
    const double spacing_ref = prior ? prior->model.a[1] - prior->model.a[0] : spacing_for(m);
    for (int line = prior ? 1 : 0; line >= 0; --line) {
        const double shift = fitter.ridge_centre(gray, m, line, so.max_line_px, median_step);
        const double sp = (m.a[1] - m.a[0]) + (line == kGroove ? shift : -shift);
        if (shift != 0 && std::abs(sp - spacing_ref) <= 2.0 * sigma_px) m.a[line] += shift;
    }
    return rc;
}

// Full resolution: the sub-pixel fit passes (one while tracking, two when detecting).
bool GrooveDetector::Impl::refine_full(const cv::Mat& gray, LinePairModel& m, const std::optional<SearchPrior>& prior,
                                       SubpixelOptions& so, int row_base, std::array<LineEvidence, 2>& ev) {
    const CameraGeometry& cam = cfg.camera;
    if (prior && prior->single_pass) {
        // Tracking: the prediction is close; one pass on every other row (still hundreds of
        // rows), with a smaller per-row search.
        so.row_step = 2 * row_base;
        so.max_shift = 2;
        if (!fitter.refine(gray, m, so, ev)) return false;
    } else {
        // The first pass may correct a shape the coarse levels got wrong by several pixels
        // at the image ends (a bend pulled by flame or glare): a wider per-row search and a
        // wider robust scale; the second pass is the precise one. The first reads every 8th
        // row (60-72 rows at 480-576): it only re-centres the model for the second.
        so.row_step = 8 * row_base;
        so.max_shift = std::clamp(static_cast<int>(std::lround(6.0 * cam.height / 480.0)), 5, 16);
        so.tukey0 = so.max_shift + 2.0;
        if (!fitter.refine(gray, m, so, ev)) return false;
        so.row_step = row_base;
        so.max_shift = SubpixelOptions{}.max_shift;
        so.tukey0 = SubpixelOptions{}.tukey0;
        if (!fitter.refine(gray, m, so, ev)) return false;
    }
    return true;
}

// ---- Confidence per line: coverage, contrast over noise, fit, ambiguity, spacing. ----
void GrooveDetector::Impl::assess_lines(const cv::Mat& gray, const LinePairModel& m,
                                        const std::array<LineEvidence, 2>& ev, const std::array<double, 2>& ambiguity,
                                        const std::optional<SearchPrior>& prior, int half_window, int median_step,
                                        Measurement& out) {
    const CameraGeometry& cam = cfg.camera;
    // A long parallel structure close to a line (within ~3 mm) is a rival the coarse
    // profile cannot separate from the line itself.
    // Even a weaker one: which of two coherent parallel lines is the scribed one cannot be
    // told from one frame, so any rival well above the texture lowers the confidence.
    std::array<double, 2> close{0, 0};
    const int reach = std::clamp(static_cast<int>(std::lround(3.0 / cam.mm_per_px(y0))), half_window + 4, 48);
    for (int line = 0; line < 2; ++line) close[line] = fitter.close_rival(gray, m, line, ev[line], reach, median_step);

    out.found = true;
    out.model = m;
    const double mu = spacing_for(m);
    const double z = std::abs((m.a[1] - m.a[0]) - mu) / sigma_px;
    const double c_spacing = smoothstep(3.0, 2.0, z);
    for (int line = 0; line < 2; ++line) {
        const LineEvidence& e = ev[line];
        const double f = e.rows_in_view > 0 ? static_cast<double>(e.rows_inlier) / e.rows_in_view : 0.0;
        const double snr = e.contrast / std::max(0.5, e.noise);
        // A line placed on a short stretch of the image (a groove leaving it at a corner, seen
        // on a tenth of the rows read) is less seen however well those rows match: the track
        // asserted such a groove 4 px off at 0.99 (seed 2, sequence 146, frame 19).
        const double len = e.rows_read > 0 ? static_cast<double>(e.rows_inlier) / e.rows_read : 0.0;
        const double seen = smoothstep(0.15, 0.45, f) * smoothstep(0.5, 1.5, snr) *
                            smoothstep(1.2, 0.5, e.residual_rms) * smoothstep(0.08, 0.25, len);
        const double c = seen * smoothstep(0.9, 0.6, ambiguity[line]) * smoothstep(0.3, 0.15, close[line]) * c_spacing;
        out.support[line] = std::clamp(seen, 0.0, 1.0);
        out.half_width_px[line] = e.half_width;
        double moved = 0;
        if (prior)
            for (double y : {0.0, 0.5 * (cam.height - 1), cam.height - 1.0})
                moved = std::max(moved, std::abs(m.x(line, y) - prior->model.x(line, y)));
        const LineEvidence& o = ev[1 - line];
        const double fo = o.rows_in_view > 0 ? static_cast<double>(o.rows_inlier) / o.rows_in_view : 0.0;
        out.features[line] = {f, std::log(std::max(1e-3, snr)), std::min(e.residual_rms, 5.0), ambiguity[line],
                              std::min(close[line], 2.0), std::min(z, 6.0), prior ? 1.0 : 0.0, std::min(moved, 20.0),
                              fo, std::clamp(c, 0.0, 1.0)};
        // The documented meaning, from one fitted model in every mode (docs/accuracy.md). A
        // line placed wholly outside the image has nothing to be seen by, and is scored wrong
        // wherever its truth lies in the image (score.py): its probability is 0, not what the
        // model makes of its partner's evidence (a pair shifted by one line, its groove beyond
        // the image edge, outranked the right pair whose calibration line was barely seen).
        out.confidence[line] = e.rows_in_view > 0 ? calibrated_confidence(out.features[line]) : 0.0f;
    }
}

// ---- Plate quantities at the torch row (vision/plate_quantities.hpp). ----
void GrooveDetector::Impl::set_plate_quantities(const LinePairModel& m, Measurement& out) const {
    const CameraGeometry& cam = cfg.camera;
    const PlateQuantities q = plate_quantities(cam, m, torch_row);
    out.offset_mm = q.offset_mm;
    out.spacing_mm = q.spacing_mm;
    out.heading_deg = q.heading_deg;
    out.curvature_per_m = q.curvature_per_m;
}


GrooveDetector::GrooveDetector(const DetectorConfig& cfg) : impl_(std::make_unique<Impl>(cfg)) {}
GrooveDetector::~GrooveDetector() = default;
const DetectorConfig& GrooveDetector::config() const { return impl_->cfg; }
// The pyramid's 1/2 level and its edges for this frame (all columns, or only bands
// around `around` when a tracker supplies it); false when the frame is unusable.
bool GrooveDetector::Impl::prepare(const cv::Mat& gray, std::uint64_t frame_id, const LinePairModel* around,
                                   double margin_px) {
    prepared = false;
    const CameraGeometry& cam = cfg.camera;
    if (gray.empty() || gray.type() != CV_8UC1 || gray.cols != cam.width || gray.rows != cam.height) return false;
    cv::resize(gray, half, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
    if (around) {
        // Column band of each line over the whole height, at the 1/2 level, merged when they touch.
        bands.clear();
        for (int line = 0; line < 2; ++line) {
            double lo = 1e18, hi = -1e18;
            for (int i = 0; i <= 8; ++i) {
                const double x = around->x(line, (cam.height - 1) * i / 8.0);
                lo = std::min(lo, x);
                hi = std::max(hi, x);
            }
            const int x0 = static_cast<int>(std::floor((lo - margin_px + 0.5) * 0.5 - 0.5));
            const int x1 = static_cast<int>(std::ceil((hi + margin_px + 0.5) * 0.5 - 0.5)) + 1;
            bands.emplace_back(std::clamp(x0, 0, half.cols), std::clamp(x1, 0, half.cols));
        }
        std::sort(bands.begin(), bands.end());
        if (bands.size() == 2 && bands[1].first <= bands[0].second) {
            bands[0].second = std::max(bands[0].second, bands[1].second);
            bands.pop_back();
        }
        EdgeOptions eo;
        eo.hist_row_step = kTrackHistRowStep;
        e2.compute(half, 0.5, eo, bands);
    } else {
        // The amplitude histogram every 4th row, as tracking: its quantiles from ~27k
        // samples at 768x576.
        EdgeOptions eo;
        eo.hist_row_step = kTrackHistRowStep;
        e2.compute(half, 0.5, eo);
    }
    prepared = true;
    prepared_frame = frame_id;
    return true;
}

Measurement GrooveDetector::detect(const cv::Mat& gray, std::uint64_t frame_id, const std::optional<SearchPrior>& prior) {
    impl_->prepared = false;
    return impl_->detect(gray, frame_id, prior);
}
bool GrooveDetector::prepare(const cv::Mat& gray, std::uint64_t frame_id) {
    return impl_->prepare(gray, frame_id, nullptr, 0);
}
bool GrooveDetector::prepare(const cv::Mat& gray, std::uint64_t frame_id, const LinePairModel& around,
                             double margin_px) {
    return impl_->prepare(gray, frame_id, &around, margin_px);
}
const EdgeImage& GrooveDetector::half_edges() const { return impl_->e2; }
Measurement GrooveDetector::assess(const cv::Mat& gray, std::uint64_t frame_id, const LinePairModel& m) {
    Measurement out;
    out.frame_id = frame_id;
    out.torch_row = impl_->torch_row;
    const CameraGeometry& cam = impl_->cfg.camera;
    if (gray.empty() || gray.type() != CV_8UC1 || gray.cols != cam.width || gray.rows != cam.height) return out;
    SearchPrior p;
    p.model = m;
    return impl_->finish(gray, m, {0.0, 0.0}, p, out, true);
}
Measurement GrooveDetector::detect_prepared(const cv::Mat& gray, std::uint64_t frame_id,
                                            const std::optional<SearchPrior>& prior) {
    return impl_->detect(gray, frame_id, prior);
}

}  // namespace seamtrack::vision
