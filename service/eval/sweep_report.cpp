// docs/accuracy.md and the reliability figure of `seamtrack sweep`.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "dataset/dataset.hpp"
#include "service/eval/sweep.hpp"

namespace seamtrack::eval {

namespace {

std::string fmt(const char* f, double v) {
    if (!std::isfinite(v)) return "-";
    char b[64];
    std::snprintf(b, sizeof b, f, v);
    return b;
}
// Shares near 1 or 0 need more digits than a percent with one decimal shows.
std::string share(double v) { return fmt(v > 0.999 || v < 0.001 ? "%.4f" : "%.3f", v); }

const cv::Scalar kModeColour[kSweepModes] = {cv::Scalar(200, 110, 20), cv::Scalar(20, 120, 230)};  // BGR: blue, orange

// The plot square: x in [L, L+S], y in [T, T+S]; confidence maps to x, share correct to y.
struct PlotSquare {
    static constexpr int L = 100, T = 80, S = 580;
    static int px(double c) { return static_cast<int>(std::lround(L + c * S)); }
    static int py(double a) { return static_cast<int>(std::lround(T + (1 - a) * S)); }
};
constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;

// Grid, axes, ticks, the diagonal and the axis labels.
void draw_frame(cv::Mat& img) {
    using P = PlotSquare;
    const int L = P::L, T = P::T, S = P::S;
    for (int i = 0; i <= 10; ++i) {
        const double v = i / 10.0;
        cv::line(img, {P::px(v), T}, {P::px(v), T + S}, cv::Scalar(230, 230, 230), 1, cv::LINE_AA);
        cv::line(img, {L, P::py(v)}, {L + S, P::py(v)}, cv::Scalar(230, 230, 230), 1, cv::LINE_AA);
        char b[8];
        std::snprintf(b, sizeof b, "%.1f", v);
        cv::putText(img, b, {P::px(v) - 14, T + S + 24}, kFont, 0.5, cv::Scalar(60, 60, 60), 1, cv::LINE_AA);
        cv::putText(img, b, {L - 42, P::py(v) + 5}, kFont, 0.5, cv::Scalar(60, 60, 60), 1, cv::LINE_AA);
    }
    cv::rectangle(img, {L, T}, {L + S, T + S}, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
    // The diagonal (perfect calibration), dashed.
    for (int k = 0; k < 40; k += 2)
        cv::line(img, {P::px(k / 40.0), P::py(k / 40.0)}, {P::px((k + 1) / 40.0), P::py((k + 1) / 40.0)},
                 cv::Scalar(120, 120, 120), 1, cv::LINE_AA);

    // Labels.
    cv::putText(img, "Confidence reliability: share of lines within tolerance per confidence bin", {L - 60, 36}, kFont,
                0.62, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
    cv::putText(img, "confidence (mean in bin)", {L + S / 2 - 110, T + S + 56}, kFont, 0.6, cv::Scalar(0, 0, 0), 1,
                cv::LINE_AA);
    cv::Mat label(30, 220, CV_8UC3, cv::Scalar(255, 255, 255));
    cv::putText(label, "share correct", {20, 22}, kFont, 0.6, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
    cv::Mat rot;
    cv::rotate(label, rot, cv::ROTATE_90_COUNTERCLOCKWISE);
    rot.copyTo(img(cv::Rect(12, T + S / 2 - 110, rot.cols, rot.rows)));
}

// Pooled: a black polyline through the bins; per mode: discs sized by count.
void draw_bins(cv::Mat& img, const SweepResult& r, int max_count) {
    using P = PlotSquare;
    auto radius = [&](int count) {
        return 3 + static_cast<int>(std::lround(15 * std::sqrt(static_cast<double>(count) / max_count)));
    };
    std::vector<cv::Point> poly;
    for (const auto& b : r.rel_pooled.bins)
        if (b.count > 0) poly.emplace_back(P::px(b.mean_conf), P::py(b.share_correct));
    if (poly.size() >= 2) cv::polylines(img, poly, false, cv::Scalar(0, 0, 0), 2, cv::LINE_AA);
    for (const auto& p : poly) cv::circle(img, p, 3, cv::Scalar(0, 0, 0), cv::FILLED, cv::LINE_AA);
    for (int mode = 0; mode < kSweepModes; ++mode)
        for (const auto& b : r.rel[static_cast<std::size_t>(mode)].bins) {
            if (b.count == 0) continue;
            const cv::Point c(P::px(b.mean_conf), P::py(b.share_correct));
            cv::circle(img, c, radius(b.count), kModeColour[mode], 2, cv::LINE_AA);
        }
}

// Right of the plot: one entry per mode, the pooled curve and the diagonal, then notes.
void draw_legend(cv::Mat& img, const SweepResult& r, int max_count) {
    const int lx = PlotSquare::L + PlotSquare::S + 30;
    int ly = PlotSquare::T + 20;
    auto legend = [&](const cv::Scalar& col, bool disc, const std::string& a, const std::string& b) {
        if (disc)
            cv::circle(img, {lx + 10, ly - 5}, 8, col, 2, cv::LINE_AA);
        else
            cv::line(img, {lx, ly - 5}, {lx + 20, ly - 5}, col, 2, cv::LINE_AA);
        cv::putText(img, a, {lx + 30, ly}, kFont, 0.55, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
        cv::putText(img, b, {lx + 30, ly + 22}, kFont, 0.45, cv::Scalar(80, 80, 80), 1, cv::LINE_AA);
        ly += 60;
    };
    for (int mode = 0; mode < kSweepModes; ++mode) {
        const auto& rel = r.rel[static_cast<std::size_t>(mode)];
        legend(kModeColour[mode], true, std::string(mode == 0 ? "detection alone" : "tracking engine"),
               "ECE " + fmt("%.4f", rel.ece) + ", n = " + std::to_string(rel.samples));
    }
    legend(cv::Scalar(0, 0, 0), false, "both pooled", "ECE " + fmt("%.4f", r.rel_pooled.ece));
    legend(cv::Scalar(120, 120, 120), false, "perfect calibration", "(the diagonal)");
    ly += 10;
    cv::putText(img, "disc area ~ samples in bin", {lx, ly}, kFont, 0.45, cv::Scalar(80, 80, 80), 1, cv::LINE_AA);
    cv::putText(img, "(largest: " + std::to_string(max_count) + ")", {lx, ly + 20}, kFont, 0.45, cv::Scalar(80, 80, 80),
                1, cv::LINE_AA);
    cv::putText(img, "one sample = one line in one frame;", {lx, ly + 50}, kFont, 0.45, cv::Scalar(80, 80, 80), 1,
                cv::LINE_AA);
    cv::putText(img, "not found = confidence 0", {lx, ly + 70}, kFont, 0.45, cv::Scalar(80, 80, 80), 1, cv::LINE_AA);
}

void create_parent_directories(const std::string& path) {
    std::error_code ec;
    const auto parent = std::filesystem::path(path).parent_path();
    if (!parent.empty()) std::filesystem::create_directories(parent, ec);
}

}  // namespace

void write_reliability_png(const std::string& path, const SweepResult& r) {
    cv::Mat img(760, 1000, CV_8UC3, cv::Scalar(255, 255, 255));
    draw_frame(img);
    int max_count = 1;
    for (const auto& rel : r.rel)
        for (const auto& b : rel.bins) max_count = std::max(max_count, b.count);
    draw_bins(img, r, max_count);
    draw_legend(img, r, max_count);
    create_parent_directories(path);
    if (!cv::imwrite(path, img)) throw std::runtime_error(path + ": cannot write");
}

namespace {

// Title, how to reproduce, what was run; the engine's exceptions if any.
void report_run(std::ostringstream& o, const SweepResult& r, const SweepOptions& opt, const SweepReportInfo& info) {
    int frames_total = 0;
    std::map<std::string, int> sizes;
    for (const auto& q : r.sequences) {
        frames_total += static_cast<int>(q.frames[0].size());
        ++sizes[std::to_string(q.scenario.spec.camera.width) + "x" + std::to_string(q.scenario.spec.camera.height)];
    }
    o << "# Accuracy over generated sequences\n\n"
      << "Written by `seamtrack sweep` (service/eval/sweep.cpp, the scenes from sim/scene_generator.cpp); "
         "regenerate rather than edit. Reproduce with\n\n"
      << "    " << info.command << "\n\n"
      << "Seed " << opt.seed << ": " << opt.sequences << " sequences of " << opt.frames << " frames (" << frames_total
      << " frames, each run twice: detection alone with a fresh `GrooveDetector` per sequence, and the "
         "`TrackingEngine` over the sequence). Frame sizes:";
    bool first = true;
    for (const auto& [k, v] : sizes) o << (first ? " " : ", ") << k << " " << v, first = false;
    if (!r.no_pair.empty())
        o << "; and " << r.no_pair.size() << " plates with no line pair (section \"Plates with no line pair\")";
    o << ". The results do not depend on `--jobs`; this run took " << fmt("%.1f", r.seconds / 60) << " min with "
      << info.jobs << " job(s).\n\n";
    if (r.engine_errors[0] + r.engine_errors[1] > 0)
        o << "**The engine threw an exception on " << r.engine_errors[0] << " frames in detection and "
          << r.engine_errors[1] << " in tracking** (scored as not found); the first: `" << r.first_error
          << "`. `--per-sequence FILE` gives the `seamtrack synth` command that writes that sequence.\n\n";
}

// The knobs and their ranges (draw_scenario).
void report_draw(std::ostringstream& o, const SweepOptions& opt) {
    o << "## What is drawn\n\n"
         "Each sequence draws every knob of the scene generator across its range (uniform unless stated); "
         "sequence *i* is also forced into condition bucket *i* mod 18, so that every bucket is populated. "
         "The engine is told the nominal spacing (its prior) and the travel per frame; the torch row is the "
         "bottom row.\n\n"
         "| knob | range |\n|---|---|\n"
         "| frame size | 640x480, 768x576, 1024x768, 1280x1024 (large share "
      << fmt("%.2f", opt.large_share)
      << " besides the forced ones) |\n"
         "| field of view | focal 1700 px x width/640 x 0.85..1.15, camera height 234..286 mm |\n"
         "| pitch | 0 (30%) or 0..20 degrees |\n"
         "| groove | engraved or bevel (50%); bevel band 2..6 mm or 6..12 mm (30%), kerf 0.5..5 mm, edge step 25..55 "
         "grey, brighter or darker |\n"
         "| calibration line | bright (70%) or dark; width 0.2..0.35 mm (30%) or log-uniform 0.3..1.5 mm; contrast "
         "20..60 |\n"
         "| engraved groove | width as the calibration line; contrast 40..90 |\n"
         "| exposure | target mean grey 30..60 (15%), 170..210 (12%) or 60..165, reached by a gain 0.3..1.8 on a "
         "plate level 80..160; vignetting 0 or 0.1..1 (30%) |\n"
         "| sensor noise | sigma 2..6, or 6..8 (20%); every line's contrast after the gain at least 3x sigma, except "
         "the faint ones drawn at 3..4x |\n"
         "| blur | optics sigma 0.4..1.1 px; motion blur 0, 0.5..3 or 3..6 px (25%) |\n"
         "| motion | travel 0.5..3.5 or 3.5..5 mm/frame (25%); heading 0 or +-1..12 degrees (40%) half way; "
         "curvature 0 or +-0.3..5 /m (35%), the travel reduced so the heading turns by at most +-12 degrees; "
         "the camera follows the path's chord (drift); lateral oscillation 1..7 mm over 8..24 frames (25%) |\n"
         "| spacing | prior 25..42 mm; the plate's off by 8..15% (20%) or within 5% |\n"
         "| distractors | flame 0 or 0.3..1 (20%), glare 0..1, rust 0..1, nicks 0..0.6, texture 0.5..1, wear "
         "0..0.5, scratches 0..1 (near-parallel share 0.35 or 0.5..0.9), grinding streaks 0 or 0.2..1 (25%) |\n\n";
}

// The frames where a line is clipped white on nearly every row: its pixels are not in the
// image, so the honest answer there is "not sure". What each mode asserted and got right on
// them, and the washed-out bucket's tracking acc_both on its other frames.
void report_unseen(std::ostringstream& o, const SweepResult& r) {
    const int wb = sweep_washed_out_bucket();
    int frames = 0, seqs = 0, w_frames = 0, w_right = 0;
    std::array<int, kSweepModes> as{}, right{};
    for (const SweepSequence& q : r.sequences) {
        const bool in_w = std::find(q.buckets.begin(), q.buckets.end(), wb) != q.buckets.end();
        seqs += q.measured.unseen_line_frames() > 0 ? 1 : 0;
        for (std::size_t n = 0; n < q.measured.line_unseen.size(); ++n) {
            const bool unseen = q.measured.line_unseen[n] != 0;
            for (int mode = 0; mode < kSweepModes; ++mode) {
                const auto& fs = q.frames[static_cast<std::size_t>(mode)];
                if (n >= fs.size()) continue;
                const SweepFrame& f = fs[n];
                const bool ok = sweep_line_ok(f, 0, q.tol_px) && sweep_line_ok(f, 1, q.tol_px);
                if (unseen) {
                    as[static_cast<std::size_t>(mode)] += sweep_asserted(f) ? 1 : 0;
                    right[static_cast<std::size_t>(mode)] += ok ? 1 : 0;
                } else if (in_w && mode == 1) {
                    ++w_frames;
                    w_right += ok ? 1 : 0;
                }
            }
            frames += unseen ? 1 : 0;
        }
    }
    if (frames == 0) return;
    o << "\nA line not in the image: on " << frames << " frames (" << seqs << " sequences) a line is clipped white "
      << "on " << fmt("%.0f", 100 * kSweepUnseenShare) << "% of its rows or more, so nothing of it is left to see; "
      << "\"not sure\" is the right answer there. Detection asserted " << as[0] << " of them (right on " << right[0]
      << "), tracking " << as[1] << " (right on " << right[1] << ").";
    if (w_frames > 0)
        o << " On the washed-out bucket's other " << w_frames << " frames tracking acc_both is "
          << share(static_cast<double>(w_right) / w_frames) << ".";
    o << " The targets still count these frames.\n";
}

// How much of what tracking gets wrong is on sequences where a line is washed out (the
// bucket of that name): there most of the line is not in the image to be seen.
void report_washed_out(std::ostringstream& o, const SweepResult& r) {
    if (r.stats.empty()) return;
    const SweepStats& all = r.stats[0][1];
    const SweepStats& w = r.stats[static_cast<std::size_t>(sweep_washed_out_bucket())][1];
    const double wrong_all = all.frames * (1 - all.acc_both), wrong_w = w.frames * (1 - w.acc_both);
    const int rest = all.frames - w.frames;
    o << "\nWashed-out lines: " << w.sequences << " sequences (" << w.frames << " frames) have a line clipped white on "
      << "half its rows or more. They hold " << fmt("%.0f", wrong_w) << " of the " << fmt("%.0f", wrong_all)
      << " frames tracking gets wrong in the whole sweep";
    if (rest > 0)
        o << "; on the other " << all.sequences - w.sequences << " sequences its acc_both is "
          << share((all.frames * all.acc_both - w.frames * w.acc_both) / rest);
    o << ". This is a measurement of the rendered frames, not a target: the issue's targets count every sequence.\n";
    int out_of_view = 0, seqs = 0;
    for (const SweepSequence& q : r.sequences) {
        out_of_view += q.measured.out_of_view_frames;
        seqs += q.measured.out_of_view_frames > 0 ? 1 : 0;
    }
    report_unseen(o, r);
    if (out_of_view > 0 && all.frames > out_of_view)
        o << "\nOut of view: on " << out_of_view << " frames (" << seqs << " sequences) a line lies outside the image on "
          << "every row, where `score.py` counts it missed whatever an engine outputs. On the other frames tracking "
          << "acc_both is " << share(all.frames * all.acc_both / (all.frames - out_of_view)) << ".\n";
}

// One row per bucket and mode, then the bucket definitions.
void report_buckets(std::ostringstream& o, const SweepResult& r) {
    const auto& names = sweep_bucket_names();
    const auto& defs = sweep_bucket_definitions();
    o << "## Results per condition\n\n"
         "Per frame, scored like `score.py` (mean absolute x error per line over the rows, every 4th, where the "
         "truth is in the image; >= 80% of them estimated; tol = 2 px x max(1, width/768)). acc_both: both lines "
         "correct; asserted: both confidences >= 0.5; confident_wrong: asserted while a line is wrong. The mm, "
         "heading and curvature errors are at the torch row against the plate truth "
         "(`vision::plate_truth_at_row`), over the asserted frames only: what the robot would act on.\n\n"
         "| bucket | seqs | mode | frames | acc_both | asserted | confident_wrong | groove mm p95 | heading deg p95 "
         "| curvature 1/m p95 |\n|---|---:|---|---:|---:|---:|---:|---:|---:|---:|\n";
    for (std::size_t b = 0; b < r.stats.size(); ++b)
        for (int mode = 0; mode < kSweepModes; ++mode) {
            const SweepStats& s = r.stats[b][static_cast<std::size_t>(mode)];
            o << "| " << (mode == 0 ? names[b] : "") << " | " << (mode == 0 ? std::to_string(s.sequences) : "") << " | "
              << kSweepModeNames[static_cast<std::size_t>(mode)] << " | " << s.frames << " | " << share(s.acc_both)
              << " | " << share(s.asserted) << " | " << share(s.confident_wrong) << " | " << fmt("%.3f", s.groove_mm_p95)
              << " | " << fmt("%.2f", s.heading_deg_p95) << " | " << fmt("%.2f", s.curvature_per_m_p95) << " |\n";
        }
    o << "\nBuckets (a sequence may be in several):\n\n";
    for (std::size_t b = 0; b < names.size(); ++b) o << "- **" << names[b] << "**: " << defs[b] << "\n";
    report_washed_out(o, r);
}

// What the engine says on the frames that show no line pair (draw_no_pair_scenario).
void report_no_pair(std::ostringstream& o, const SweepResult& r, const SweepOptions& opt) {
    if (r.no_pair.empty()) return;
    // The split as drawn (draw_no_pair_scenario), read from the scenarios.
    int blank = 0, lines_end = 0;
    for (const SweepSequence& q : r.no_pair) {
        if (q.scenario.lines_end == 0)
            ++blank;
        else
            lines_end = q.scenario.lines_end;
    }
    o << "\n## Plates with no line pair\n\n"
      << r.no_pair.size() << " more sequences of " << opt.frames << " frames, drawn like the others (every knob, "
      << "every bucket; a disjoint seed) but rendered without their lines: " << blank << " show no line pair on any "
      << "frame, and " << r.no_pair.size() - static_cast<std::size_t>(blank) << " show it on their first " << lines_end
      << " frames only, then the same plate without it, as past a plate's edge (a track must not "
      << "outlive its lines). Counted are the frames without lines: *valid* is what the Modbus valid bit would "
      << "say (both confidences >= 0.5, the default `engine.min_confidence`), *a line* is either line's "
      << "confidence >= 0.5 in its own register. `--ci` fails on any valid frame here.\n\n"
      << "| mode | frames without lines | valid | of which after the lines ended | a line >= 0.5 | highest "
         "confidence (no-pair sequence) |\n|---|---:|---:|---:|---:|---|\n";
    for (int mode = 0; mode < kSweepModes; ++mode) {
        const NoPairStats& st = r.no_pair_stats[static_cast<std::size_t>(mode)];
        o << "| " << kSweepModeNames[static_cast<std::size_t>(mode)] << " | " << st.frames << " | " << st.valid_frames
          << " | " << st.after_end_valid << " | " << st.line_frames << " | " << fmt("%.3f", st.max_conf) << " ("
          << st.worst_sequence << ") |\n";
    }
}

// ECE per mode, the figure, and the bins per mode.
void report_reliability(std::ostringstream& o, const SweepResult& r, const SweepReportInfo& info) {
    o << "\n## Confidence reliability\n\n"
         "One sample per line and frame: its confidence (0 when no pair was placed) and whether that line is "
         "within the tolerance. Expected calibration error (ECE, bins weighted by their counts): detection alone **"
      << fmt("%.4f", r.rel[0].ece) << "**, tracking **" << fmt("%.4f", r.rel[1].ece) << "**, both pooled "
      << fmt("%.4f", r.rel_pooled.ece) << ".\n\n"
      << "![reliability](" << info.png_path << ")\n\n"
      << "| confidence bin | detect: samples | mean conf | share correct | track: samples | mean conf | share correct "
         "|\n|---|---:|---:|---:|---:|---:|---:|\n";
    for (std::size_t b = 0; b < 10; ++b) {
        char lbl[32];
        std::snprintf(lbl, sizeof lbl, "%.1f-%.1f", b / 10.0, (b + 1) / 10.0);
        o << "| " << lbl;
        for (int mode = 0; mode < kSweepModes; ++mode) {
            const auto& bin = r.rel[static_cast<std::size_t>(mode)].bins[b];
            o << " | " << bin.count << " | " << (bin.count ? fmt("%.3f", bin.mean_conf) : "-") << " | "
              << (bin.count ? fmt("%.3f", bin.share_correct) : "-");
        }
        o << " |\n";
    }
}

// How to read the tables, the CI subset and the confidence fit: fixed text.
void report_notes(std::ostringstream& o) {
    o << "\n## How to read\n\n"
         "Each bucket gathers the sequences that have one hard condition (they usually have others too: every "
         "knob is drawn in every sequence), so a bucket's row says how the engine fares when that condition is "
         "present, not in isolation; *all* is the overall figure. acc_both is the share of frames where both lines "
         "are right whatever the engine claims; asserted is how often it claims so; confident_wrong is the "
         "dangerous case (the robot would follow a wrong line) and must stay near zero. A low asserted share with "
         "a high acc_both means the confidence is too shy; a confident_wrong above zero means it is too bold. The "
         "reliability figure says the same per line: points on the diagonal mean that a confidence of 0.8 is right "
         "80% of the time; points below it are over-confident. The error percentiles are over asserted frames, so "
         "they describe the outputs the robot uses; '-' means no asserted frame. Buckets with fewer than 5 "
         "sequences are indicative only.\n\n";

    o << "## The CI subset\n\n"
         "`seamtrack sweep --ci` (CTest `accuracy.sweep_ci`, label accuracy) runs 200 sequences of 30 frames, "
         "mostly at the smaller sizes, covering every bucket, on one core (about 2 minutes). It fails, with one "
         "line per check, on a regression: detection acc_both < 0.93 or tracking < 0.975 overall, confident_wrong "
         "> 0.003 in either mode overall, ECE > 0.05 in either mode, any engine exception, any frame valid "
         "on its 40 plates with no line pair, or "
         "tracking acc_both below "
         "detection's - 0.01 in any bucket (floors: today's CI figures less a margin, `sweep_floor_checks` in "
         "service/eval/sweep.cpp; raise them as the engine improves). It also lists, without failing, the issue's "
         "targets not yet met: tracking acc_both >= 0.98 overall and >= 0.95 in every bucket with >= 5 sequences, "
         "confident_wrong <= 0.001 in either mode, ECE <= 0.05 in either mode, nothing valid with no line pair.\n";

    o << "\n## Fitting the confidence model\n\n"
         "The confidence is two logistic models of the per-line features (`Measurement::features`, "
         "`vision/confidence_model.hpp`), split by the hand-set gate (docs/algorithm.md section 8): one for the "
         "lines the gate asserts, which may lower a line's probability even below 0.5, and one for the lines it "
         "withholds, capped at 0.49. So calibration can withdraw an assertion the gate makes, never make one it "
         "withholds (`Sweep.CalibrationNeverAssertsWhatTheGateWithholds`); the price is the 0.4-0.5 bin above, "
         "where withheld lines that are mostly right sit at the cap. "
         "`seamtrack sweep --fit-confidence vision/confidence_coefficients.inc` renders a training set (400 "
         "sequences x 20 frames, seeds disjoint from the sweep's), takes every line the engine placed in both modes "
         "with its features and the label \"within the tolerance\", fits each side by logistic regression "
         "(Newton/IRLS, small L2 ridge on standardised features, written as raw-feature coefficients), writes the "
         "file with the command, the sample counts and the train log-loss in its header, and prints the ECE and "
         "confident_wrong of the new model on a separate test set (100 x 20) next to the compiled model's. The "
         "tracker's decisions depend on the confidence, so after rebuilding with new coefficients, fit once more "
         "and rerun this sweep for the real figures.\n";
}

}  // namespace

void write_sweep_report(const std::string& path, const SweepResult& r, const SweepOptions& opt,
                        const SweepReportInfo& info) {
    std::ostringstream o;
    report_run(o, r, opt, info);
    report_draw(o, opt);
    report_buckets(o, r);
    report_no_pair(o, r, opt);
    report_reliability(o, r, info);
    report_notes(o);
    create_parent_directories(path);
    write_text_file(path, o.str());
}

}  // namespace seamtrack::eval
