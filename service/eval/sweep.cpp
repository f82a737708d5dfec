#include "service/eval/sweep.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <mutex>
#include <numbers>
#include <stdexcept>
#include <thread>

#include <opencv2/core.hpp>

#include "dataset/dataset.hpp"
#include "service/eval/scorer.hpp"
#include "sim/plate_truth.hpp"
#include "vision/groove_detector.hpp"
#include "vision/random.hpp"
#include "vision/tracking_engine.hpp"

namespace seamtrack::eval {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;

// ---- Buckets ---------------------------------------------------------------

enum Bucket : int {
    kAll,
    kLowLight,
    kOverExposed,
    kHighNoise,
    kMotionBlur,
    kThinFaint,
    kWideBevel,
    kSpacingOff,
    kPitch,
    kCurved,
    kHeading,
    kLarge,
    kFlame,
    kGlare,
    kFastLateral,
    kFastTravel,
    kScratchesParallel,
    kGrinding,
    kVignetting,
    kForcibleCount,  // the buckets above may be forced by the draw; those below are only measured
    kWashedOut = kForcibleCount,
    kBucketCount
};

// Thresholds of the buckets (the draw below aims at them when it forces a bucket).
constexpr double kLowGrey = 60, kHighGrey = 165;
constexpr double kHighNoiseSigma = 6, kBlurPx = 3, kThinMm = 0.3, kFaintRatio = 4;
constexpr double kWideBevelMm = 6, kSpacingOffRel = 0.08, kPitchDeg = 12, kCurvedPerM = 2, kHeadingDeg = 5;
constexpr int kLargeWidth = 1024;
constexpr double kFlameLevel = 0.3, kGlareLevel = 0.6, kFastLateralPx = 10, kFastTravelMm = 3.5;
constexpr double kParallelLevel = 0.35, kGrindingLevel = 0.5, kVignettingLevel = 0.5;
constexpr double kWashedOutShare = 0.5;

// Lowest line contrast after the exposure gain, over the noise sigma.
double contrast_to_noise(const vision::SceneSpec& s) {
    double c = s.calibration_contrast;
    c = std::min(c, s.groove == vision::GrooveStyle::kEngraved ? s.groove_contrast : s.bevel_contrast);
    return c * s.exposure_gain / std::max(1e-9, s.noise_sigma);
}
double thinnest_line_mm(const vision::SceneSpec& s) {
    return s.groove == vision::GrooveStyle::kEngraved ? std::min(s.calibration_width_mm, s.groove_width_mm)
                                                      : s.calibration_width_mm;
}

// ---- The draw --------------------------------------------------------------

constexpr std::uint64_t kScenarioKey = 0x5EE9A11CE5D3A7B1ull;
constexpr std::uint64_t kNoPairKey = 0x0A0FA12B1A7E5EEDull;  // the set of plates with no line pair

// One sequence's random stream, and the bucket it is forced into.
struct Draw {
    vision::Rng r;
    int forced;
    Draw(std::uint64_t seed, int index, int forced_bucket)
        : r(seed ^ kScenarioKey, static_cast<std::uint64_t>(index) + 1), forced(forced_bucket) {}
    bool is(Bucket b) const { return forced == b; }
    double uni(double a, double b) { return r.uniform(a, b); }
    double loguni(double a, double b) { return std::exp(r.uniform(std::log(a), std::log(b))); }
    bool chance(double p) { return r.uniform() < p; }
    double sign() { return r.uniform() < 0.5 ? -1.0 : 1.0; }
};

// X of line i (0 calibration, 1 groove) on the plate at camera Z in frame n:
// the generator's path model (scene_generator.hpp).
double line_x_mm(const vision::SceneSpec& s, int line, int n, double Z) {
    const double nd = n;
    const double T = nd * s.travel_mm_per_frame;
    double x0 = s.calibration_x_mm + nd * s.drift_mm_per_frame;
    if (s.lateral_osc_mm != 0 && s.lateral_osc_period_frames > 0)
        x0 += s.lateral_osc_mm * std::sin(2 * kPi * nd / s.lateral_osc_period_frames + s.lateral_osc_phase_deg * kDeg);
    const double Zp = Z + T, k = s.curvature_per_m / 1000.0;
    return x0 + std::tan(s.heading_deg * kDeg) * Zp + 0.5 * k * Zp * Zp + (line == 1 ? s.line_spacing_mm : 0.0);
}

// Both lines inside [3%, 97%] of the width (the groove inside 92%, so some of a
// bevel band shows) at the top, centre and bottom rows of every frame.
bool pair_stays_in_view(const vision::SceneSpec& s, int frames) {
    const auto& cam = s.camera;
    const double W = cam.width;
    for (int n = 0; n < frames; ++n)
        for (double row : {0.0, cam.height / 2.0, cam.height - 1.0}) {
            double X = 0, Z = 0;
            if (!cam.image_to_plate(cam.cx, row, X, Z)) continue;
            for (int line = 0; line < 2; ++line) {
                double x = 0, y = 0;
                if (!cam.plate_to_image(line_x_mm(s, line, n, Z), Z, x, y)) return false;
                if (x < 0.03 * W || x > (line == 1 ? 0.92 : 0.97) * W) return false;
            }
        }
    return true;
}

}  // namespace

const std::vector<std::string>& sweep_bucket_names() {
    static const std::vector<std::string> kNames{
        "all",          "low light",     "over-exposed",   "high gain noise",    "motion blur",
        "thin/faint lines", "wide bevel", "spacing off prior", "pitch >= 12",    "curved",
        "angled heading", "large frames", "flame",          "glare",              "fast lateral",
        "fast travel",  "scratches parallel", "grinding streaks", "vignetting", "washed-out line"};
    return kNames;
}

const std::vector<std::string>& sweep_bucket_definitions() {
    static const std::vector<std::string> kDefs{
        "every sequence",
        "mean grey of the frames < 60",
        "mean grey >= 165 (plate highlights clipped at 255)",
        "sensor noise sigma >= 6 grey levels",
        "motion blur >= 3 px along the travel",
        "a line <= 0.3 mm wide (calibration, or engraved groove), or its contrast after the gain <= 4x the noise",
        "bevel band >= 6 mm",
        "true spacing more than 8% off the prior",
        "camera pitch >= 12 degrees",
        "|curvature| >= 2 /m",
        "|heading| at the torch row >= 5 degrees in some frame",
        "frames >= 1024 px wide",
        "flame >= 0.3",
        "glare >= 0.6",
        "the groove moves >= 10 px between two frames at the torch row",
        "travel >= 3.5 mm per frame",
        "scratch density x share nearly along the lines >= 0.35",
        "grinding streaks >= 0.5",
        "vignetting >= 0.5",
        "a line clipped white (most pixels within 4 px of it >= 250) on half its rows or more (measured, never forced)",
    };
    return kDefs;
}

int sweep_washed_out_bucket() { return kWashedOut; }

std::vector<int> sweep_buckets_of(const SweepScenario& sc, const SweepMeasured& m) {
    const vision::SceneSpec& s = sc.spec;
    std::vector<int> b{kAll};
    auto add = [&](bool cond, Bucket k) {
        if (cond) b.push_back(k);
    };
    add(m.mean_grey < kLowGrey, kLowLight);
    add(m.mean_grey >= kHighGrey, kOverExposed);
    add(s.noise_sigma >= kHighNoiseSigma, kHighNoise);
    add(s.motion_blur_px >= kBlurPx, kMotionBlur);
    add(thinnest_line_mm(s) <= kThinMm || contrast_to_noise(s) <= kFaintRatio, kThinFaint);
    add(s.groove == vision::GrooveStyle::kBevel && s.bevel_width_mm >= kWideBevelMm, kWideBevel);
    add(std::abs(s.line_spacing_mm / sc.prior_spacing_mm - 1) > kSpacingOffRel, kSpacingOff);
    add(s.camera.pitch_deg >= kPitchDeg, kPitch);
    add(std::abs(s.curvature_per_m) >= kCurvedPerM, kCurved);
    add(m.max_abs_heading_deg >= kHeadingDeg, kHeading);
    add(s.camera.width >= kLargeWidth, kLarge);
    add(s.flame >= kFlameLevel, kFlame);
    add(s.glare >= kGlareLevel, kGlare);
    add(m.peak_motion_px >= kFastLateralPx, kFastLateral);
    add(s.travel_mm_per_frame >= kFastTravelMm, kFastTravel);
    add(s.scratches * s.scratches_parallel >= kParallelLevel, kScratchesParallel);
    add(s.grinding >= kGrindingLevel, kGrinding);
    add(s.vignetting >= kVignettingLevel, kVignetting);
    add(m.washed_out_share >= kWashedOutShare, kWashedOut);
    return b;
}

namespace {

// The draw of one sequence, in the order below (each piece draws from the
// stream in turn, so reordering them changes every later knob). d.is(b): the
// sequence is forced into bucket b.

// Frame size, field of view (focal and height vary the mm per px), pitch.
void draw_camera(Draw& d, double large_share, vision::CameraGeometry& cam) {
    const bool large = d.is(kLarge) || d.chance(large_share);
    const bool bigger = d.chance(0.5);
    const int W = large ? (bigger ? 1280 : 1024) : (bigger ? 768 : 640);
    const int H = large ? (bigger ? 1024 : 768) : (bigger ? 576 : 480);
    cam.width = W, cam.height = H;
    cam.cx = (W - 1) / 2.0, cam.cy = (H - 1) / 2.0;
    cam.focal_px = 1700.0 * W / 640.0 * d.uni(0.85, 1.15);
    cam.height_mm = 260.0 * d.uni(0.9, 1.1);
    cam.pitch_deg = d.is(kPitch) ? d.uni(kPitchDeg, 20) : d.chance(0.3) ? 0.0 : d.uni(0, 20);
}

// Lines: style, widths, contrasts.
void draw_lines(Draw& d, vision::SceneSpec& s) {
    s.groove = d.is(kWideBevel) || d.chance(0.5) ? vision::GrooveStyle::kBevel : vision::GrooveStyle::kEngraved;
    s.bevel_width_mm = d.is(kWideBevel) || d.chance(0.3) ? d.uni(kWideBevelMm, 12) : d.uni(2, kWideBevelMm);
    s.gap_width_mm = d.uni(0.5, 5);
    s.bevel_contrast = d.uni(25, 55);
    s.bevel_sign = d.chance(0.5) ? 1 : -1;
    s.calibration_bright = d.chance(0.7);
    s.calibration_width_mm = d.chance(0.3) ? d.uni(0.2, 0.35) : d.loguni(0.3, 1.5);
    s.groove_width_mm = d.chance(0.3) ? d.uni(0.2, 0.35) : d.loguni(0.3, 1.5);
    s.calibration_contrast = d.uni(20, 60);
    s.groove_contrast = d.uni(40, 90);
}

// Exposure: a target mean grey, reached by the gain from the plate level
// (the vignetting's mean fall-off compensated); the sensor noise.
void draw_exposure(Draw& d, vision::SceneSpec& s) {
    s.plate_level = d.uni(80, 160);
    s.vignetting = d.is(kVignetting) ? d.uni(kVignettingLevel, 1) : d.chance(0.3) ? d.uni(0.1, 1) : 0.0;
    const double u_exp = d.uni(0, 1);
    const double target = d.is(kLowLight)      ? d.uni(30, 55)
                          : d.is(kOverExposed) ? d.uni(180, 210)
                          : u_exp < 0.15       ? d.uni(30, 60)
                          : u_exp < 0.27       ? d.uni(170, 210)
                                               : d.uni(60, 165);
    s.exposure_gain = std::clamp(target / (s.plate_level * (1 - 0.7 * s.vignetting / 3)), 0.3, 1.8);
    s.noise_sigma = d.is(kHighNoise) || d.chance(0.2) ? d.uni(kHighNoiseSigma, 8) : d.uni(2, kHighNoiseSigma);
}

// Thin or faint on purpose, else every line at least 3x the noise after the gain
// (the darkest sample dataset's "lines a few grey levels above the noise").
// Over-exposure clips highlights, not the line itself: a bright calibration
// line (or bevel) must fit under 250 at the plate's mean, else it is drawn dark.
void draw_line_visibility(Draw& d, vision::SceneSpec& s) {
    const double g = s.exposure_gain;
    auto at_least = [&](double& c, double ratio) { c = std::max(c, ratio * s.noise_sigma / g); };
    at_least(s.calibration_contrast, 3);
    at_least(s.groove_contrast, 3);
    at_least(s.bevel_contrast, 3);
    if (d.is(kThinFaint)) {
        const double pick = d.uni(0, 3);
        if (pick < 1) {
            s.calibration_width_mm = d.uni(0.2, kThinMm);
        } else if (pick < 2 && s.groove == vision::GrooveStyle::kEngraved) {
            s.groove_width_mm = d.uni(0.2, kThinMm);
        } else {
            s.noise_sigma = d.uni(4, 8);
            s.calibration_contrast = d.uni(3, kFaintRatio) * s.noise_sigma / g;
        }
    }
    const double headroom = 250 / g - s.plate_level;
    if (s.calibration_bright && s.calibration_contrast > headroom) {
        if (headroom >= 3 * s.noise_sigma / g)
            s.calibration_contrast = headroom;
        else
            s.calibration_bright = false;
    }
    if (s.bevel_sign > 0 && s.bevel_contrast > headroom) s.bevel_sign = -1;
}

// Blur and motion: travel, heading and curvature over a sequence of `frames`.
void draw_motion(Draw& d, int frames, vision::SceneSpec& s) {
    s.blur_px = d.uni(0.4, 1.1);
    s.motion_blur_px = d.is(kMotionBlur) || d.chance(0.25) ? d.uni(kBlurPx, 6)
                       : d.chance(0.5)                     ? d.uni(0.5, kBlurPx)
                                                           : 0.0;
    s.travel_mm_per_frame = d.is(kFastTravel) || d.chance(0.25) ? d.uni(kFastTravelMm, 5) : d.uni(0.5, kFastTravelMm);
    const double heading = d.is(kHeading)  ? d.sign() * d.uni(kHeadingDeg, 12)
                           : d.chance(0.4) ? d.sign() * d.uni(1, 12)
                                           : 0.0;
    s.curvature_per_m = d.is(kCurved)    ? d.sign() * d.uni(kCurvedPerM, 5)
                        : d.chance(0.35) ? d.sign() * d.uni(0.3, 5)
                                         : 0.0;
    // The heading turns by curvature x travel over the sequence: keep that within
    // +-12 degrees about the drawn heading (slower travel, or less curvature when
    // fast travel is the point).
    const double span = std::max(1, frames - 1);
    const double kmm = std::abs(s.curvature_per_m) / 1000.0;
    if (kmm * s.travel_mm_per_frame * span > 0.42) {
        if (d.is(kFastTravel))
            s.curvature_per_m *= 0.42 / (kmm * s.travel_mm_per_frame * span);
        else
            s.travel_mm_per_frame = 0.42 / (kmm * span);
    }
    const double k = s.curvature_per_m / 1000.0;
    const double T_total = s.travel_mm_per_frame * span;
    // The drawn heading is the one half way; the camera follows the path's chord
    // (drift), as the robot follows the seam.
    const double tan_h0 = std::tan(heading * kDeg) - 0.5 * k * T_total;
    s.heading_deg = std::atan(tan_h0) / kDeg;
    s.drift_mm_per_frame = -s.travel_mm_per_frame * (tan_h0 + 0.5 * k * T_total) + d.uni(-0.05, 0.05);
}

// Spacing: the prior is the nominal, the plate's may be off by up to 15%.
void draw_spacing(Draw& d, SweepScenario& sc) {
    sc.prior_spacing_mm = d.uni(25, 42);
    const double off =
        d.is(kSpacingOff) || d.chance(0.2) ? d.sign() * d.uni(kSpacingOffRel + 0.005, 0.15) : d.uni(-0.05, 0.05);
    sc.spec.line_spacing_mm = sc.prior_spacing_mm * (1 + off);
}

// Quick lateral corrections, forced ones reaching 12 px per frame at the torch
// row; then where the pair starts.
void draw_lateral(Draw& d, vision::SceneSpec& s) {
    const auto& cam = s.camera;
    const double mmpx = cam.mm_per_px(cam.height - 1);
    if (d.is(kFastLateral) || d.chance(0.25)) {
        s.lateral_osc_period_frames = d.uni(8, 24);
        s.lateral_osc_mm = d.uni(1, 7);
        const double need = 12 * mmpx * s.lateral_osc_period_frames / (2 * kPi);
        if (d.is(kFastLateral) && s.lateral_osc_mm < need) {
            s.lateral_osc_mm = std::min(need, 7.0);
            s.lateral_osc_period_frames = std::max(6.0, 2 * kPi * s.lateral_osc_mm / (12 * mmpx));
        }
        s.lateral_osc_phase_deg = d.uni(0, 360);
    }
    s.calibration_x_mm = -0.5 * s.line_spacing_mm + d.uni(-6, 6);
}

void draw_distractors(Draw& d, vision::SceneSpec& s) {
    s.flame = d.is(kFlame) || d.chance(0.2) ? d.uni(kFlameLevel, 1) : 0.0;
    s.glare = d.is(kGlare) ? d.uni(kGlareLevel, 1) : d.uni(0, 1);
    if (d.is(kLowLight)) {
        // Glare and flame would lift the mean grey out of the bucket.
        s.glare *= 0.3;
        s.flame = 0;
    }
    s.rust = d.uni(0, 1);
    s.nicks = d.uni(0, 0.6);
    s.texture = d.uni(0.5, 1);
    s.calibration_wear = d.uni(0, 0.5);
    if (d.is(kScratchesParallel)) {
        s.scratches = d.uni(0.6, 1);
        s.scratches_parallel = d.uni(0.6, 0.9);
    } else {
        s.scratches = d.uni(0, 1);
        s.scratches_parallel = d.chance(0.3) ? d.uni(0.5, 0.9) : 0.35;
    }
    s.grinding = d.is(kGrinding) ? d.uni(kGrindingLevel, 1) : d.chance(0.25) ? d.uni(0.2, 1) : 0.0;
}

// Keep the pair in view over the whole sequence: pull it towards the centre,
// then shrink the sideways motion.
void keep_pair_in_view(vision::SceneSpec& s, int frames) {
    for (int attempt = 0; attempt < 16 && !pair_stays_in_view(s, frames); ++attempt) {
        const double centre = -0.5 * s.line_spacing_mm;
        s.calibration_x_mm = centre + 0.6 * (s.calibration_x_mm - centre);
        if (attempt >= 2) {
            s.lateral_osc_mm *= 0.85;
            s.drift_mm_per_frame *= 0.9;  // the residual after following the chord
        }
        if (attempt >= 6) s.heading_deg *= 0.85;
    }
}

}  // namespace

SweepScenario draw_scenario(std::uint64_t seed, int index, int frames, double large_share) {
    SweepScenario sc;
    sc.index = index;
    sc.forced = 1 + index % (kForcibleCount - 1);
    Draw d(seed, index, sc.forced);
    sc.scene_seed = d.r.next();
    vision::SceneSpec& s = sc.spec;
    draw_camera(d, large_share, s.camera);
    draw_lines(d, s);
    draw_exposure(d, s);
    draw_line_visibility(d, s);
    draw_motion(d, frames, s);
    draw_spacing(d, sc);
    draw_lateral(d, s);
    draw_distractors(d, s);
    keep_pair_in_view(s, frames);
    return sc;
}

SweepScenario draw_no_pair_scenario(std::uint64_t seed, int index, int frames, double large_share) {
    SweepScenario sc = draw_scenario(seed ^ kNoPairKey, index, frames, large_share);
    sc.lines_end = index % 2 == 0 ? 0 : frames / 3;
    return sc;
}

// ---- One sequence ----------------------------------------------------------

namespace {

// The scorer's tables of one sequence: the truth and each mode's predictions, at `rows`.
struct SequenceTables {
    std::vector<int> rows;
    SeamTable truth;
    std::array<SeamTable, kSweepModes> pred;

    SequenceTables(int height, int row_step) {
        for (int y = 0; y < height; y += row_step) rows.push_back(y);
        truth.columns = row_columns(rows);
        for (auto& p : pred) p.columns = truth.columns, p.has_confidence = true;
    }

    void add_truth(const vision::SceneFrame& f, int n) {
        for (int line = 0; line < 2; ++line) {
            SeamEntry e;
            for (int y : rows) {
                const double v = f.truth_x[static_cast<std::size_t>(line)][static_cast<std::size_t>(y)];
                e.x.push_back(std::isfinite(v) ? v : kNaN);
            }
            truth.entries[{n, line}] = std::move(e);
        }
    }

    // Fills the frame's confidences and writes its prediction rows, as eval does.
    void add_prediction(int mode, int n, const vision::Measurement& m, SweepFrame& fr) {
        for (int line = 0; line < 2; ++line) {
            const double c = m.confidence[static_cast<std::size_t>(line)];
            // As eval writes it: NaN would count as asserted in score.py.
            fr.conf[static_cast<std::size_t>(line)] = m.found && std::isfinite(c) ? std::clamp(c, 0.0, 1.0) : 0.0;
            SeamEntry e;
            e.confidence = fr.conf[static_cast<std::size_t>(line)];
            for (int y : rows) {
                const double x = m.found ? m.model.x(line, y) : kNaN;
                e.x.push_back(std::isfinite(x) ? x : kNaN);
            }
            pred[static_cast<std::size_t>(mode)].entries[{n, line}] = std::move(e);
        }
    }
};

// What the buckets measure on the rendered frames, accumulated frame by frame.
struct FrameMeasures {
    double pixels;  // per frame
    double grey = 0, sat = 0, washed = 0, prev_x = kNaN;

    // The larger share, of the two lines, of the rows where the line cannot be seen.
    static double washed_out_share(const vision::SceneFrame& f) {
        return std::max(vision::washed_out_share(f, 0), vision::washed_out_share(f, 1));
    }

    // A line whose truth is outside [0, width) on every row (score.py scores only the rows
    // inside the image, and a line with none is missed).
    static bool out_of_view(const vision::SceneFrame& f) {
        for (int line = 0; line < 2; ++line) {
            bool seen = false;
            for (const double x : f.truth_x[static_cast<std::size_t>(line)])
                seen = seen || (std::isfinite(x) && x >= 0 && x < f.image.cols);
            if (!seen) return true;
        }
        return false;
    }

    void add(const vision::SceneFrame& f, const vision::PlateTruth& pt, double torch, SweepMeasured& m) {
        grey += cv::mean(f.image)[0];
        sat += static_cast<double>(cv::countNonZero(f.image == 255)) / pixels;
        const double w = washed_out_share(f);
        washed += w;
        m.line_unseen.push_back(w >= kSweepUnseenShare ? 1 : 0);
        m.out_of_view_frames += out_of_view(f) ? 1 : 0;
        const double gx = f.truth_x[vision::kGroove][static_cast<std::size_t>(torch)];
        if (std::isfinite(gx) && std::isfinite(prev_x))
            m.peak_motion_px = std::max(m.peak_motion_px, std::abs(gx - prev_x));
        prev_x = gx;
        if (std::isfinite(pt.heading_deg))
            m.max_abs_heading_deg = std::max(m.max_abs_heading_deg, std::abs(pt.heading_deg));
    }
    void finish(int frames, SweepMeasured& m) const {
        m.mean_grey = grey / std::max(1, frames);
        m.saturated_share = sat / std::max(1, frames);
        m.washed_out_share = washed / std::max(1, frames);
    }
};

// Both engines on frame n; an exception is counted, its first message kept, and
// the frame taken as not found.
std::array<vision::Measurement, kSweepModes> run_engines(vision::GrooveDetector& detector,
                                                         vision::TrackingEngine& tracker, const cv::Mat& image, int n,
                                                         SweepSequence& out) {
    const auto id = static_cast<std::uint64_t>(n);
    const double travel = out.scenario.spec.travel_mm_per_frame;
    std::array<vision::Measurement, kSweepModes> ms{};
    for (int mode = 0; mode < kSweepModes; ++mode) {
        try {
            ms[static_cast<std::size_t>(mode)] =
                mode == 0 ? detector.detect(image, id) : tracker.process(image, id, travel);
        } catch (const std::exception& e) {
            ms[static_cast<std::size_t>(mode)] = vision::Measurement{};  // not found
            if (out.engine_errors[0] + out.engine_errors[1] == 0)
                out.first_error = "sequence " + std::to_string(out.scenario.index) + " frame " + std::to_string(n) +
                                  " " + kSweepModeNames[static_cast<std::size_t>(mode)] + ": " + e.what();
            ++out.engine_errors[static_cast<std::size_t>(mode)];
        }
    }
    return ms;
}

// The groove (mm), heading and curvature errors at the torch row against the plate truth; inf when not found.
void torch_row_errors(const vision::Measurement& m, const vision::SceneFrame& f, const vision::PlateTruth& pt,
                      double torch, double mmpx_torch, SweepFrame& fr) {
    if (m.found) {
        fr.groove_torch_mm =
            std::abs(m.model.x(vision::kGroove, torch) - f.truth_model.x(vision::kGroove, torch)) * mmpx_torch;
        fr.heading_err_deg = std::abs(m.heading_deg - pt.heading_deg);
        fr.curvature_err_per_m = std::abs(m.curvature_per_m - pt.curvature_per_m);
        if (!std::isfinite(fr.groove_torch_mm)) fr.groove_torch_mm = kInf;
        if (!std::isfinite(fr.heading_err_deg)) fr.heading_err_deg = kInf;
        if (!std::isfinite(fr.curvature_err_per_m)) fr.curvature_err_per_m = kInf;
    } else {
        fr.groove_torch_mm = fr.heading_err_deg = fr.curvature_err_per_m = kInf;
    }
}

}  // namespace

SweepSequence run_sequence(const SweepScenario& sc, int frames, int row_step) {
    const auto t0 = std::chrono::steady_clock::now();
    SweepSequence out;
    out.scenario = sc;
    const vision::SceneSpec& s = sc.spec;
    const auto& cam = s.camera;
    const double torch = cam.height - 1;
    const double mmpx_torch = cam.mm_per_px(torch);

    vision::DetectorConfig dc;
    dc.camera = cam;
    dc.line_spacing_mm = sc.prior_spacing_mm;
    dc.torch_row = torch;
    vision::TrackingConfig tc;
    tc.travel_mm_per_frame = s.travel_mm_per_frame;
    vision::GrooveDetector detector(dc);
    vision::TrackingEngine tracker(dc, tc);
    const vision::SceneGenerator gen(s, sc.scene_seed);
    vision::SceneSpec blank_spec = s;
    blank_spec.lines_visible = false;
    const vision::SceneGenerator blank(blank_spec, sc.scene_seed);  // frames from sc.lines_end on

    SequenceTables tables(cam.height, row_step);
    for (auto& v : out.frames) v.resize(static_cast<std::size_t>(frames));
    FrameMeasures measures{static_cast<double>(cam.width) * cam.height};
    for (int n = 0; n < frames; ++n) {
        const bool lines = sc.lines_end < 0 || n < sc.lines_end;
        const vision::SceneFrame f = (lines ? gen : blank).render(static_cast<std::uint64_t>(n));
        const vision::PlateTruth pt = vision::plate_truth_at_row(s, f, torch);
        measures.add(f, pt, torch, out.measured);
        tables.add_truth(f, n);
        const auto ms = run_engines(detector, tracker, f.image, n, out);
        for (int mode = 0; mode < kSweepModes; ++mode) {
            const vision::Measurement& m = ms[static_cast<std::size_t>(mode)];
            SweepFrame& fr = out.frames[static_cast<std::size_t>(mode)][static_cast<std::size_t>(n)];
            fr.found = m.found;
            fr.features = m.features;
            tables.add_prediction(mode, n, m, fr);
            torch_row_errors(m, f, pt, torch, mmpx_torch, fr);
        }
    }
    measures.finish(frames, out.measured);

    for (int mode = 0; mode < kSweepModes; ++mode) {
        const Score sc_mode = score(tables.truth, tables.pred[static_cast<std::size_t>(mode)], cam.width, mmpx_torch);
        out.tol_px = sc_mode.tol_px;
        for (int n = 0; n < frames; ++n)
            out.frames[static_cast<std::size_t>(mode)][static_cast<std::size_t>(n)].err =
                sc_mode.err[static_cast<std::size_t>(n)];
    }
    out.buckets = sweep_buckets_of(sc, out.measured);
    out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return out;
}

// ---- Aggregates ------------------------------------------------------------

Reliability reliability(const std::vector<std::pair<double, bool>>& samples) {
    Reliability r;
    std::array<double, 10> sum_conf{}, sum_ok{};
    for (const auto& [c, ok] : samples) {
        const int b = std::clamp(static_cast<int>(std::floor(c * 10)), 0, 9);
        ++r.bins[static_cast<std::size_t>(b)].count;
        sum_conf[static_cast<std::size_t>(b)] += c;
        sum_ok[static_cast<std::size_t>(b)] += ok ? 1.0 : 0.0;
    }
    r.samples = static_cast<int>(samples.size());
    for (std::size_t b = 0; b < 10; ++b) {
        auto& bin = r.bins[b];
        if (bin.count == 0) continue;
        bin.mean_conf = sum_conf[b] / bin.count;
        bin.share_correct = sum_ok[b] / bin.count;
        r.ece += static_cast<double>(bin.count) / r.samples * std::abs(bin.share_correct - bin.mean_conf);
    }
    return r;
}

namespace {

SweepStats stats_of(const std::vector<const SweepSequence*>& seqs, int mode) {
    SweepStats st;
    int both = 0, as = 0, cw = 0;
    std::vector<double> gmm, hd, cv;
    for (const SweepSequence* q : seqs) {
        ++st.sequences;
        for (const SweepFrame& f : q->frames[static_cast<std::size_t>(mode)]) {
            ++st.frames;
            const bool ok = sweep_line_ok(f, 0, q->tol_px) && sweep_line_ok(f, 1, q->tol_px);
            both += ok;
            if (sweep_asserted(f)) {
                ++as;
                cw += !ok;
                gmm.push_back(f.groove_torch_mm);
                hd.push_back(f.heading_err_deg);
                cv.push_back(f.curvature_err_per_m);
            }
        }
    }
    const double n = std::max(1, st.frames);
    st.acc_both = both / n;
    st.asserted = as / n;
    st.confident_wrong = cw / n;
    st.asserted_frames = as;
    st.groove_mm_p95 = percentile(gmm, 0.95);
    st.heading_deg_p95 = percentile(hd, 0.95);
    st.curvature_per_m_p95 = percentile(cv, 0.95);
    return st;
}

// The frames of the no-pair set that show no line pair, and what the engine said on them.
NoPairStats no_pair_stats_of(const std::vector<SweepSequence>& seqs, int mode) {
    NoPairStats st;
    for (const SweepSequence& q : seqs) {
        ++st.sequences;
        const auto& frames = q.frames[static_cast<std::size_t>(mode)];
        for (auto n = static_cast<std::size_t>(std::max(0, q.scenario.lines_end)); n < frames.size(); ++n) {
            const SweepFrame& f = frames[n];
            ++st.frames;
            const bool valid = sweep_asserted(f);
            const double c = std::max(f.conf[0], f.conf[1]);
            st.valid_frames += valid;
            st.line_frames += c >= 0.5;
            (q.scenario.lines_end == 0 ? st.blank_valid : st.after_end_valid) += valid;
            if (c > st.max_conf || st.worst_sequence < 0) st.max_conf = c, st.worst_sequence = q.scenario.index;
        }
    }
    return st;
}

}  // namespace

std::vector<SweepSequence> run_sequences(std::uint64_t seed, int count, int frames, double large_share, int jobs,
                                         const std::function<void(int, int, double)>& progress, bool no_pair) {
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<SweepSequence> out(static_cast<std::size_t>(std::max(0, count)));
    // Sequences are independent: each worker takes the next index; results go to
    // their slot, so nothing depends on the number of jobs.
    std::atomic<int> next{0}, done{0};
    std::mutex mutex;
    std::exception_ptr failure;
    auto worker = [&] {
        for (int i = next++; i < count; i = next++) {
            try {
                const SweepScenario sc = no_pair ? draw_no_pair_scenario(seed, i, frames, large_share)
                                                 : draw_scenario(seed, i, frames, large_share);
                out[static_cast<std::size_t>(i)] = run_sequence(sc, frames);
            } catch (const std::exception& e) {
                const std::lock_guard<std::mutex> lock(mutex);
                if (!failure)
                    failure = std::make_exception_ptr(std::runtime_error(std::string(no_pair ? "no-pair " : "") +
                                                                         "sequence " + std::to_string(i) + " (seed " +
                                                                         std::to_string(seed) + "): " + e.what()));
                next = count;
            }
            const int k = ++done;
            if (progress) {
                const std::lock_guard<std::mutex> lock(mutex);
                progress(k, count, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
            }
        }
    };
    const int n_jobs = std::clamp(jobs, 1, 256);
    if (n_jobs == 1) {
        worker();
    } else {
        std::vector<std::thread> pool;
        pool.reserve(static_cast<std::size_t>(n_jobs));
        for (int j = 0; j < n_jobs; ++j) pool.emplace_back(worker);
        for (auto& t : pool) t.join();
    }
    if (failure) std::rethrow_exception(failure);
    return out;
}

std::string synth_command(const SweepScenario& sc, int frames, const std::string& outdir) {
    const vision::SceneSpec& s = sc.spec;
    std::string c = "seamtrack synth " + outdir + " --force";
    auto opt = [&](const char* name, double v) {
        char b[64];
        std::snprintf(b, sizeof b, " --%s %.10g", name, v);
        c += b;
    };
    opt("frames", frames);
    c += " --seed " + std::to_string(sc.scene_seed);
    opt("width", s.camera.width);
    opt("height", s.camera.height);
    opt("focal", s.camera.focal_px);
    opt("cx", s.camera.cx);
    opt("cy", s.camera.cy);
    opt("camera-height", s.camera.height_mm);
    opt("pitch", s.camera.pitch_deg);
    opt("spacing", s.line_spacing_mm);
    opt("prior-spacing", sc.prior_spacing_mm);
    opt("calibration-x", s.calibration_x_mm);
    opt("heading", s.heading_deg);
    opt("curvature", s.curvature_per_m);
    opt("drift", s.drift_mm_per_frame);
    opt("travel", s.travel_mm_per_frame);
    c += s.groove == vision::GrooveStyle::kBevel ? " --groove bevel" : " --groove engraved";
    if (!s.calibration_bright) c += " --calibration-dark";
    opt("wear", s.calibration_wear);
    opt("rust", s.rust);
    opt("scratches", s.scratches);
    opt("scratches-parallel", s.scratches_parallel);
    opt("glare", s.glare);
    opt("flame", s.flame);
    opt("noise", s.noise_sigma);
    opt("texture", s.texture);
    opt("nicks", s.nicks);
    opt("blur", s.blur_px);
    opt("plate-level", s.plate_level);
    opt("calibration-width", s.calibration_width_mm);
    opt("calibration-contrast", s.calibration_contrast);
    opt("groove-width", s.groove_width_mm);
    opt("groove-contrast", s.groove_contrast);
    opt("bevel-width", s.bevel_width_mm);
    opt("kerf", s.gap_width_mm);
    opt("bevel-contrast", s.bevel_contrast);
    opt("bevel-sign", s.bevel_sign);
    opt("exposure", s.exposure_gain);
    opt("vignetting", s.vignetting);
    opt("grinding", s.grinding);
    opt("motion-blur", s.motion_blur_px);
    opt("lateral-osc", s.lateral_osc_mm);
    opt("lateral-osc-period", s.lateral_osc_period_frames);
    opt("lateral-osc-phase", s.lateral_osc_phase_deg);
    if (sc.lines_end >= 0) c += " --lines-end " + std::to_string(sc.lines_end);
    return c;
}

nlohmann::json sequence_json(const SweepSequence& q) {
    nlohmann::json j;
    j["index"] = q.scenario.index;
    if (q.scenario.lines_end >= 0) j["lines_end"] = q.scenario.lines_end;  // the no-pair set
    j["forced"] = q.scenario.forced >= 0 ? nlohmann::json(sweep_bucket_names()[static_cast<std::size_t>(q.scenario.forced)])
                                         : nlohmann::json(nullptr);
    std::vector<std::string> b;
    for (int k : q.buckets) b.push_back(sweep_bucket_names()[static_cast<std::size_t>(k)]);
    j["buckets"] = b;
    j["mean_grey"] = q.measured.mean_grey;
    j["saturated_share"] = q.measured.saturated_share;
    j["washed_out_share"] = q.measured.washed_out_share;
    j["out_of_view_frames"] = q.measured.out_of_view_frames;
    j["unseen_line_frames"] = q.measured.unseen_line_frames();
    j["peak_motion_px"] = q.measured.peak_motion_px;
    j["max_abs_heading_deg"] = q.measured.max_abs_heading_deg;
    j["seconds"] = q.seconds;
    j["engine_errors"] = {{"detect", q.engine_errors[0]}, {"track", q.engine_errors[1]}};
    if (!q.first_error.empty()) j["first_engine_error"] = q.first_error;
    for (int mode = 0; mode < kSweepModes; ++mode) {
        const SweepStats st = stats_of({&q}, mode);
        j[kSweepModeNames[static_cast<std::size_t>(mode)]] = {
            {"acc_both", st.acc_both}, {"asserted", st.asserted}, {"confident_wrong", st.confident_wrong}};
    }
    j["synth"] = synth_command(q.scenario, static_cast<int>(q.frames[0].size()),
                               "sweep_seq" + std::to_string(q.scenario.index));
    return j;
}

SweepResult run_sweep(const SweepOptions& opt) {
    if (opt.sequences < 1) throw std::invalid_argument("--sequences must be >= 1");
    if (opt.frames < 2) throw std::invalid_argument("--frames must be >= 2");
    const auto t0 = std::chrono::steady_clock::now();
    if (opt.no_pair_sequences < 0) throw std::invalid_argument("--no-pair-sequences must be >= 0");
    SweepResult r;
    const int total = opt.sequences + opt.no_pair_sequences;
    const auto progress_from = [&](int offset) -> std::function<void(int, int, double)> {
        if (!opt.progress) return {};
        return [&opt, offset, total](int done, int, double sec) { opt.progress(offset + done, total, sec); };
    };
    r.sequences = run_sequences(opt.seed, opt.sequences, opt.frames, opt.large_share, opt.jobs, progress_from(0));
    r.no_pair = run_sequences(opt.seed, opt.no_pair_sequences, opt.frames, opt.large_share, opt.jobs,
                              progress_from(opt.sequences), true);
    for (int mode = 0; mode < kSweepModes; ++mode)
        r.no_pair_stats[static_cast<std::size_t>(mode)] = no_pair_stats_of(r.no_pair, mode);

    r.stats.resize(kBucketCount);
    for (int b = 0; b < kBucketCount; ++b) {
        std::vector<const SweepSequence*> in;
        for (const auto& q : r.sequences)
            if (std::find(q.buckets.begin(), q.buckets.end(), b) != q.buckets.end()) in.push_back(&q);
        for (int mode = 0; mode < kSweepModes; ++mode) r.stats[static_cast<std::size_t>(b)][static_cast<std::size_t>(mode)] = stats_of(in, mode);
    }
    for (const auto* set : {&r.sequences, &r.no_pair})
        for (const auto& q : *set) {
            if (r.first_error.empty()) r.first_error = q.first_error;
            for (int mode = 0; mode < kSweepModes; ++mode)
                r.engine_errors[static_cast<std::size_t>(mode)] += q.engine_errors[static_cast<std::size_t>(mode)];
        }
    std::vector<std::pair<double, bool>> pooled;
    for (int mode = 0; mode < kSweepModes; ++mode) {
        std::vector<std::pair<double, bool>> samples;
        for (const auto& q : r.sequences)
            for (const SweepFrame& f : q.frames[static_cast<std::size_t>(mode)])
                for (int line = 0; line < 2; ++line)
                    samples.emplace_back(f.conf[static_cast<std::size_t>(line)], sweep_line_ok(f, line, q.tol_px));
        r.rel[static_cast<std::size_t>(mode)] = reliability(samples);
        pooled.insert(pooled.end(), samples.begin(), samples.end());
    }
    r.rel_pooled = reliability(pooled);
    r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (opt.ci) {
        r.failed_checks = sweep_floor_checks(r);
        r.unmet_targets = sweep_ci_checks(r);
    }
    return r;
}

namespace {
// Checks both --ci verdicts share: no engine exception, and the tracker never below
// detection - 0.01 in any bucket (the issue's own bound).
void shared_checks(const SweepResult& r, std::vector<std::string>& failed) {
    const auto& names = sweep_bucket_names();
    char buf[256];
    if (r.engine_errors[0] + r.engine_errors[1] > 0)
        failed.push_back("the engine threw on " + std::to_string(r.engine_errors[0]) + " detect and " +
                         std::to_string(r.engine_errors[1]) + " track frames (first: " + r.first_error + ")");
    for (int b = 0; b < kBucketCount; ++b) {
        const SweepStats& t = r.stats[static_cast<std::size_t>(b)][1];
        const SweepStats& d = r.stats[static_cast<std::size_t>(b)][0];
        if (t.sequences > 0 && !(t.acc_both >= d.acc_both - 0.01)) {
            std::snprintf(buf, sizeof buf, "track acc_both %.4f < detect %.4f - 0.01 in bucket '%s' (%d sequences)",
                          t.acc_both, d.acc_both, names[static_cast<std::size_t>(b)].c_str(), t.sequences);
            failed.emplace_back(buf);
        }
    }
}

// Nothing may be asserted (the Modbus valid bit) on a frame that shows no line pair, in
// either mode: the issue's own target, and a floor too, since it holds today.
void no_pair_checks(const SweepResult& r, std::vector<std::string>& failed) {
    char buf[256];
    for (int mode = 0; mode < kSweepModes; ++mode) {
        const NoPairStats& st = r.no_pair_stats[static_cast<std::size_t>(mode)];
        if (st.valid_frames > 0) {
            std::snprintf(buf, sizeof buf,
                          "%s asserted %d of %d frames that show no line pair (%d on blank plates, %d after the lines "
                          "ended; highest confidence %.3f, no-pair sequence %d)",
                          kSweepModeNames[static_cast<std::size_t>(mode)], st.valid_frames, st.frames, st.blank_valid,
                          st.after_end_valid, st.max_conf, st.worst_sequence);
            failed.emplace_back(buf);
        }
    }
}
}  // namespace

std::vector<std::string> sweep_floor_checks(const SweepResult& r) {
    // Regression floors: today's figures on the CI subset (seed 1, 200 x 30 frames) less a
    // small margin, so a change that makes the engine worse fails CI. They are not the
    // issue's targets (sweep_ci_checks); docs/accuracy.md gives both. Raise them as the
    // engine improves; never lower them to let a change through.
    std::vector<std::string> failed;
    char buf[256];
    shared_checks(r, failed);
    no_pair_checks(r, failed);
    struct Floor { const char* mode; double min_acc, max_cw, max_ece; };
    constexpr Floor kFloors[kSweepModes] = {{"detect", 0.93, 0.003, 0.05}, {"track", 0.975, 0.003, 0.05}};
    for (int mode = 0; mode < kSweepModes; ++mode) {
        const SweepStats& st = r.stats[kAll][static_cast<std::size_t>(mode)];
        const Floor& f = kFloors[mode];
        if (!(st.acc_both >= f.min_acc)) {
            std::snprintf(buf, sizeof buf, "floor: %s acc_both %.4f < %.3f overall", f.mode, st.acc_both, f.min_acc);
            failed.emplace_back(buf);
        }
        if (!(st.confident_wrong <= f.max_cw)) {
            std::snprintf(buf, sizeof buf, "floor: %s confident_wrong %.4f > %.3f overall", f.mode, st.confident_wrong,
                          f.max_cw);
            failed.emplace_back(buf);
        }
        const double ece = r.rel[static_cast<std::size_t>(mode)].ece;
        if (!(ece <= f.max_ece)) {
            std::snprintf(buf, sizeof buf, "floor: %s ECE %.4f > %.2f", f.mode, ece, f.max_ece);
            failed.emplace_back(buf);
        }
    }
    return failed;
}

std::vector<std::string> sweep_ci_checks(const SweepResult& r) {
    std::vector<std::string> failed;
    const auto& names = sweep_bucket_names();
    char buf[256];
    shared_checks(r, failed);
    no_pair_checks(r, failed);
    const SweepStats& det = r.stats[kAll][0];
    const SweepStats& trk = r.stats[kAll][1];
    if (!(trk.acc_both >= 0.98)) {
        std::snprintf(buf, sizeof buf, "track acc_both %.4f < 0.98 overall", trk.acc_both);
        failed.emplace_back(buf);
    }
    for (int b = 1; b < kBucketCount; ++b) {
        const SweepStats& t = r.stats[static_cast<std::size_t>(b)][1];
        if (t.sequences >= 5 && !(t.acc_both >= 0.95)) {
            std::snprintf(buf, sizeof buf, "track acc_both %.4f < 0.95 in bucket '%s' (%d sequences)", t.acc_both,
                          names[static_cast<std::size_t>(b)].c_str(), t.sequences);
            failed.emplace_back(buf);
        }
    }
    for (int mode = 0; mode < kSweepModes; ++mode) {
        const SweepStats& s = mode == 0 ? det : trk;
        if (!(s.confident_wrong <= 0.001)) {
            std::snprintf(buf, sizeof buf, "%s confident_wrong %.4f > 0.001 overall (%d of %d frames)",
                          kSweepModeNames[static_cast<std::size_t>(mode)], s.confident_wrong,
                          static_cast<int>(std::lround(s.confident_wrong * s.frames)), s.frames);
            failed.emplace_back(buf);
        }
        const double ece = r.rel[static_cast<std::size_t>(mode)].ece;
        if (!(ece <= 0.05)) {
            std::snprintf(buf, sizeof buf, "%s ECE %.4f > 0.05", kSweepModeNames[static_cast<std::size_t>(mode)], ece);
            failed.emplace_back(buf);
        }
    }
    return failed;
}

nlohmann::json sweep_summary_json(const SweepResult& r, const SweepOptions& opt) {
    nlohmann::json j;
    j["sequences"] = opt.sequences;
    j["frames_per_sequence"] = opt.frames;
    j["seed"] = opt.seed;
    j["ci"] = opt.ci;
    j["seconds"] = r.seconds;
    for (int mode = 0; mode < kSweepModes; ++mode) {
        const SweepStats& s = r.stats[kAll][static_cast<std::size_t>(mode)];
        nlohmann::json m;
        m["frames"] = s.frames;
        m["acc_both"] = finite_or_null(s.acc_both);
        m["asserted"] = finite_or_null(s.asserted);
        m["confident_wrong"] = finite_or_null(s.confident_wrong);
        m["groove_mm_p95"] = finite_or_null(s.groove_mm_p95);
        m["heading_deg_p95"] = finite_or_null(s.heading_deg_p95);
        m["curvature_per_m_p95"] = finite_or_null(s.curvature_per_m_p95);
        m["ece"] = finite_or_null(r.rel[static_cast<std::size_t>(mode)].ece);
        // Worst bucket (with >= 5 sequences) by acc_both.
        double worst = 2;
        std::string worst_name;
        for (int b = 1; b < kBucketCount; ++b) {
            const SweepStats& t = r.stats[static_cast<std::size_t>(b)][static_cast<std::size_t>(mode)];
            if (t.sequences >= 5 && t.acc_both < worst) worst = t.acc_both, worst_name = sweep_bucket_names()[static_cast<std::size_t>(b)];
        }
        if (!worst_name.empty()) m["worst_bucket"] = {{"name", worst_name}, {"acc_both", worst}};
        j[kSweepModeNames[static_cast<std::size_t>(mode)]] = m;
    }
    j["ece_pooled"] = finite_or_null(r.rel_pooled.ece);
    nlohmann::json np;
    np["sequences"] = opt.no_pair_sequences;
    for (int mode = 0; mode < kSweepModes; ++mode) {
        const NoPairStats& st = r.no_pair_stats[static_cast<std::size_t>(mode)];
        np[kSweepModeNames[static_cast<std::size_t>(mode)]] = {{"frames", st.frames},
                                                               {"valid_frames", st.valid_frames},
                                                               {"line_frames", st.line_frames},
                                                               {"max_confidence", st.max_conf},
                                                               {"worst_sequence", st.worst_sequence}};
    }
    j["no_line_pair"] = np;
    j["engine_errors"] = {{"detect", r.engine_errors[0]}, {"track", r.engine_errors[1]}};
    if (!r.first_error.empty()) j["first_engine_error"] = r.first_error;
    if (opt.ci) {
        j["passed"] = r.failed_checks.empty();
        j["failed_checks"] = r.failed_checks;
        j["targets_met"] = r.unmet_targets.empty();
        j["unmet_targets"] = r.unmet_targets;
    }
    return j;
}

}  // namespace seamtrack::eval
