// `seamtrack sweep`: accuracy over many generated sequences drawn across the
// whole range of conditions the engine must cover (issue 11), per condition
// bucket, for detection alone and for the tracking engine, with a reliability
// curve of the confidence; and `--fit-confidence`, which fits the logistic
// confidence model on a disjoint training set of generated sequences.
// Everything is rendered in memory; results are a pure function of the options
// (not of --jobs or --threads).
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "sim/scene_generator.hpp"
#include "vision/confidence_model.hpp"
#include "vision/measurement.hpp"

namespace seamtrack::eval {

// ---- Sequences ---------------------------------------------------------------

// One generated sequence: what is rendered and what the engine is told.
struct SweepScenario {
    int index = 0;
    vision::SceneSpec spec;         // rendered (spec.line_spacing_mm is the true spacing)
    std::uint64_t scene_seed = 1;
    double prior_spacing_mm = 35;   // the engine's prior (the nominal spacing)
    int forced = -1;                // the bucket this sequence was drawn into (-1: none)
    // From this frame on the plate is rendered without its line pair (the same plate, camera,
    // light and motion): 0 = a plate with no line pair at all, -1 = the lines on every frame.
    int lines_end = -1;
};

// Measured on the rendered frames (the buckets use them).
struct SweepMeasured {
    double mean_grey = 0;           // mean over frames of the frame mean
    double saturated_share = 0;     // share of pixels at 255, mean over frames
    double washed_out_share = 0;    // the worse line's share of rows clipped white around it, mean over frames
    double peak_motion_px = 0;      // largest frame-to-frame groove motion at the torch row
    double max_abs_heading_deg = 0; // over the frames, at the torch row
    // Frames where a line lies outside the image on every row: the scorer (score.py) counts
    // them wrong whatever an engine outputs, so no engine can be right there.
    int out_of_view_frames = 0;
    // Per frame: a line is clipped white on kSweepUnseenShare of its rows or more, so its
    // pixels are not in the image (only extrapolation from the rest could place it).
    std::vector<char> line_unseen;
    int unseen_line_frames() const { return static_cast<int>(std::count(line_unseen.begin(), line_unseen.end(), 1)); }
};

inline constexpr double kSweepUnseenShare = 0.95;

// Draws sequence `index` of the set keyed by `seed`: every knob across its
// range; sequence i is also forced into condition bucket (i mod forcible
// buckets) so every bucket is populated even in a small set. large_share: the
// share of frames >= 1024 px wide among the sequences not forced there.
SweepScenario draw_scenario(std::uint64_t seed, int index, int frames, double large_share);

// Sequence `index` of the set of plates with no line pair keyed by `seed` (disjoint from
// draw_scenario's): a scenario drawn as above, every knob across its range, rendered without
// its lines from frame 0 (even index) or from frame frames/3 on (odd: the lines end, as at a
// plate's edge, and a track must not outlive them).
SweepScenario draw_no_pair_scenario(std::uint64_t seed, int index, int frames, double large_share);

// ---- Per-frame results -----------------------------------------------------

inline constexpr int kSweepModes = 2;  // 0 = detect (detection alone), 1 = track
inline constexpr std::array<const char*, kSweepModes> kSweepModeNames{"detect", "track"};

struct SweepFrame {
    std::array<double, 2> err{};    // per line, scorer's mean abs px error (inf = missed)
    std::array<double, 2> conf{};   // per line, 0 when not found
    bool found = false;
    double groove_torch_mm = 0;     // |groove x error| at the torch row x mm/px there (inf: not found)
    double heading_err_deg = 0;     // vs plate truth at the torch row (inf: not found)
    double curvature_err_per_m = 0;
    std::array<vision::ConfidenceFeatures, 2> features{};
};

// The scorer's verdicts on one frame: the line within `tol` px; both confidences >= 0.5
// (what the Modbus valid bit says at the default engine.min_confidence).
inline bool sweep_line_ok(const SweepFrame& f, int line, double tol) {
    return f.err[static_cast<std::size_t>(line)] <= tol;
}
inline bool sweep_asserted(const SweepFrame& f) { return std::min(f.conf[0], f.conf[1]) >= 0.5; }

struct SweepSequence {
    SweepScenario scenario;
    SweepMeasured measured;
    double tol_px = 2;
    std::array<std::vector<SweepFrame>, kSweepModes> frames;
    std::vector<int> buckets;       // indices into sweep_bucket_names()
    // Frames where the engine threw (scored as not found); the first message.
    std::array<int, kSweepModes> engine_errors{};
    std::string first_error;
    double seconds = 0;             // render + engine, this sequence
};

// Renders and runs one sequence: a fresh GrooveDetector on every frame, a
// TrackingEngine over the sequence; scored exactly like eval::score(). An
// exception from the engine on a frame is counted (engine_errors) and the frame
// scored as not found, so one engine bug does not end a long sweep.
SweepSequence run_sequence(const SweepScenario& sc, int frames, int row_step = 4);

// Sequences 0..count-1 of the set keyed by seed, on `jobs` threads (results in
// index order, independent of jobs). progress(done, total, seconds) is called
// under a lock after each sequence. Rethrows the first failure.
// no_pair: the sequences of draw_no_pair_scenario instead of draw_scenario.
std::vector<SweepSequence> run_sequences(std::uint64_t seed, int count, int frames, double large_share, int jobs,
                                         const std::function<void(int, int, double)>& progress, bool no_pair = false);

// ---- Buckets and aggregates ------------------------------------------------

const std::vector<std::string>& sweep_bucket_names();
const std::vector<std::string>& sweep_bucket_definitions();
// Index of the "washed-out line" bucket, measured on the frames only (never forced by the draw).
int sweep_washed_out_bucket();
std::vector<int> sweep_buckets_of(const SweepScenario& sc, const SweepMeasured& m);

struct SweepStats {
    int sequences = 0, frames = 0;
    double acc_both = 0, asserted = 0, confident_wrong = 0;
    double groove_mm_p95 = 0;       // asserted frames; inf when none (or too many wrong)
    double heading_deg_p95 = 0, curvature_per_m_p95 = 0;  // asserted frames
    int asserted_frames = 0;
};

struct ReliabilityBin {
    int count = 0;
    double mean_conf = 0, share_correct = 0;
};
struct Reliability {
    std::array<ReliabilityBin, 10> bins{};
    int samples = 0;
    double ece = 0;                 // sum over bins of count/samples * |share_correct - mean_conf|
};
// Per line and frame: (confidence, correct). Frames not found have confidence 0.
Reliability reliability(const std::vector<std::pair<double, bool>>& samples);

// Frames showing no line pair (draw_no_pair_scenario), per mode: what the PLC would be told.
struct NoPairStats {
    int sequences = 0;
    int frames = 0;           // frames without the lines
    int valid_frames = 0;     // both confidences >= 0.5: the Modbus valid bit would be set
    int line_frames = 0;      // either confidence >= 0.5
    int blank_valid = 0;      // valid_frames on plates with no line pair at all
    int after_end_valid = 0;  // valid_frames after the lines ended
    double max_conf = 0;      // the highest confidence of either line on those frames
    int worst_sequence = -1;  // index of the sequence holding max_conf
};

struct SweepResult {
    std::vector<SweepSequence> sequences;
    std::vector<SweepSequence> no_pair;  // plates with no line pair (draw_no_pair_scenario)
    std::array<NoPairStats, kSweepModes> no_pair_stats{};
    // [bucket][mode]
    std::vector<std::array<SweepStats, kSweepModes>> stats;
    std::array<Reliability, kSweepModes> rel{};
    Reliability rel_pooled;
    double seconds = 0;
    std::array<int, kSweepModes> engine_errors{};  // frames where the engine threw, all sequences
    std::string first_error;                        // "sequence i frame n mode: what()"
    std::vector<std::string> failed_checks;  // --ci
    std::vector<std::string> unmet_targets;  // --ci: the targets not yet met (reported, not failing)
};

struct SweepOptions {
    int sequences = 300;
    int frames = 30;
    int no_pair_sequences = 60;  // plates with no line pair, or whose lines end (same frames)
    std::uint64_t seed = 1;
    int jobs = 1;                   // sequences in parallel (results do not depend on it)
    double large_share = 0.4;       // see draw_scenario
    bool ci = false;                // check the thresholds below
    std::function<void(int done, int total, double seconds)> progress;
};

SweepResult run_sweep(const SweepOptions& opt);

// The targets (tracking acc_both >= 0.98 overall and 0.95 per bucket, confident_wrong
// <= 0.001, ECE <= 0.05, tracking >= detection - 0.01 per bucket); one line per unmet target.
std::vector<std::string> sweep_ci_checks(const SweepResult& r);
// What --ci fails on: regression floors at today's figures (see sweep.cpp), no engine
// exception, and tracking >= detection - 0.01 in every bucket.
std::vector<std::string> sweep_floor_checks(const SweepResult& r);

nlohmann::json sweep_summary_json(const SweepResult& r, const SweepOptions& opt);

// The `seamtrack synth` command that writes sequence sc as a dataset (meta.json's
// line_spacing_mm = the prior), so a failing sequence can be replayed with eval.
std::string synth_command(const SweepScenario& sc, int frames, const std::string& outdir);
// One JSON object per sequence: its knobs, buckets, measured conditions and per-mode scores.
nlohmann::json sequence_json(const SweepSequence& q);

// Markdown report and reliability figure (sweep_report.cpp).
struct SweepReportInfo {
    std::string command;            // the exact command that reproduces it
    std::string png_path;           // as referenced from the report (relative to it)
    int jobs = 1, threads = 1;
};
void write_sweep_report(const std::string& path, const SweepResult& r, const SweepOptions& opt,
                        const SweepReportInfo& info);
void write_reliability_png(const std::string& path, const SweepResult& r);

// ---- Confidence fit --------------------------------------------------------

struct LogisticFit {
    vision::LogisticModel model;    // raw-feature coefficients
    int samples = 0, positives = 0, skipped = 0;
    double log_loss = 0;            // mean, on the training samples
    int iterations = 0;
};
// Newton/IRLS with an L2 ridge on standardised features (constant features get weight 0).
LogisticFit fit_logistic(const std::vector<vision::ConfidenceFeatures>& x, const std::vector<int>& y,
                         double ridge = 1.0);

struct FitOptions {
    std::uint64_t seed = 1;
    int train_sequences = 400, train_frames = 20;
    int test_sequences = 100, test_frames = 20;
    int jobs = 1;
    double large_share = 0.4;
    std::string command;            // written into the file's header
    std::function<void(const char* phase, int done, int total, double seconds)> progress;
};
struct FitResult {
    // One fit per side of the hand-set gate (vision/confidence_model.hpp): the lines it
    // asserts and the lines it withholds.
    LogisticFit asserted, withheld;
    vision::ConfidenceModel model() const { return {asserted.model, withheld.model}; }
    std::array<Reliability, kSweepModes> test_new{}, test_current{};  // test set: new vs compiled model
    // Test set, per mode: share of frames asserted (both confidences >= 0.5) with a line
    // wrong, under the new model and the compiled one (the features come from the compiled
    // engine, so in tracking this is indicative: the tracker acts on the confidence).
    std::array<double, kSweepModes> test_cw_new{}, test_cw_current{};
    int test_samples = 0;
    int engine_errors = 0;          // frames where the engine threw (training + test; scored as not found)
    double seconds = 0;
};
FitResult fit_confidence(const FitOptions& opt);
// vision/confidence_coefficients.inc format.
void write_coefficients(const std::string& path, const FitResult& r, const FitOptions& opt);
nlohmann::json fit_summary_json(const FitResult& r, const std::string& path);

}  // namespace seamtrack::eval
