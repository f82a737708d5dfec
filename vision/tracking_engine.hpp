// The engine's modes and the switch between them (detecting, tracking, lost):
// detection initialises a particle filter; while tracking, the filter's
// prediction (travel transported through the geometry plus a constant-velocity
// term) narrows the detector's search (the paper's speed-up). Every tracked
// frame is checked (the detector's confidence, a drop of the particles'
// likelihood, a result at the edge of the search range); a frame that fails is
// re-detected on the same frame, so tracking is never worse than detection
// where detection is sure. Periodic re-detections that disagree with a healthy
// track are not blindly accepted.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "vision/groove_detector.hpp"
#include "vision/measurement.hpp"
#include "vision/particle_options.hpp"
#include "vision/random.hpp"

namespace seamtrack::vision {

// vision/internal/particle_tracker.hpp: the filter the engine owns.
class ParticleTracker;
class LikelihoodMap;
struct TrackEstimate;

// Pixel quantities are for a 768 px wide image and scale with the width above that
// (as the scoring tolerance does).
struct TrackingConfig {
    ParticleOptions particles;
    double travel_mm_per_frame = 1.5;  // default motion per frame (datasets: travel_mm_per_frame)
    double accept_conf = 0.5;          // a line pair is "seen" when both confidences reach this
    int lost_after = 6;                // consecutive frames neither tracked nor re-detected before the track is dropped
    int redetect_every = 30;           // frames between full re-detections while tracking
    int disagree_to_switch = 3;        // consecutive confident disagreeing re-detections to re-lock
    double agree_px = 3.0;             // re-detection agrees when both offsets are within this
    // The lines are parallel on the plate, so their spacing in the image changes only slowly
    // (heading, perspective). A measurement or detection whose spacing differs from the
    // prediction's by more than this (px, or this share of the spacing if larger, at the top,
    // middle or bottom row) has found another edge of a line's structure (a bevel's far side
    // beside a faint facing edge) as often as a better one: it must repeat on
    // disagree_to_switch consecutive frames before it is believed.
    double spacing_jump_px = 4.0;
    double spacing_jump_share = 0.03;
    // The narrowed search covers +-(3 spreads of the cloud + search_surprise_gain x the recent
    // prediction error beyond surprise_floor_px), within these bounds.
    double max_search_px = 16.0;
    double min_search_px = 2.5;
    double search_surprise_gain = 2.0;
    double surprise_floor_px = 1.0;    // prediction errors below this are measurement noise, not motion
    double edge_share = 0.85;          // a result beyond this share of the range may be cut off by it
    double jump_px = 2.5;              // a poorly seen line moving more than this is not followed
    // ...plus this share of the line's measured half width (Measurement::half_width_px): the
    // cloud weighs edges, and across a wide line (an engraved groove 1.2 mm wide, 11 px) its
    // likelihood is nearly flat, so the cloud drifts within the line while the measurement is
    // its centre (seed 2, sweep sequence 179). Above 0 the move is also read only on the
    // rows where the line is in the image (TrackingEngine::check_track). 0: both off, the
    // move read on the top, middle and bottom rows and held to jump_px alone.
    double jump_width_share = 1.0;
    double likelihood_drop = 1.5;      // best particle's ln L1 + ln L2 this far below its recent level: lost?
    // Neither sure: another report replaces the prediction by this much confidence; and while
    // detecting, the unsure pair waiting for its repeat, searched for again, replaces the
    // frame-wide detection by this much (acquire()).
    double prefer_margin = 0.05;
    // Neither sure: the detection also replaces the prediction (or this frame's measurement)
    // when its lower confidence is higher by this much, where the gate's evidence scores alone
    // do not separate them (most_likely()).
    double prefer_conf_margin = 0.1;
    // A frame whose report is the track's own (not a detection's), with both lines at this
    // calibrated confidence or more, is not a poor frame: the lines are probably there though
    // not asserted (the withheld cap, 0.49, holds lines right about 85% of the time). It
    // neither counts toward lost_after nor clears the count (update_track()).
    double keep_conf = 0.45;
    // Neither sure, and the detection refused for its spacing or its distance, and beyond twice
    // max_search_px (another pair, not another edge beside a line; most_likely()): where it has
    // a line sure, is no less likely than what the track reports (by the gate's
    // scores, and its lower confidence within prefer_conf_margin), and repeats at the same
    // offsets from the track on this many frames in a row, the track relocks onto it: the
    // frame-wide view keeps finding that pair while the track cannot assert its own. 0: never.
    int rival_to_switch = 3;
    // ...and where the track's unsure line has nothing seen of it (coverage under
    // unseen_coverage: its probability is its partner's evidence, not its own) while the
    // rival's lines are both seen on rival_seen_coverage of their rows or more, the rival's
    // lower confidence need not match the track's: a pair shifted by one line, its groove
    // placed beyond the image edge, holds 0.49 there on no pixel of its own. 0: off.
    double unseen_coverage = 0.02;
    double rival_seen_coverage = 0.1;
    // ...and such a rival relocks on rival_clear_to_switch frames (1: its first) where the gate
    // sees both of its lines (support >= rival_clear_support) and not the track's unsure line
    // (support < track_unseen_support): a track started on a grinding streak 75 px beside a
    // faint calibration line held it at the withheld cap while detection found the line well
    // seen on every other frame (seed 2, sweep sequence 96). 0: as rival_to_switch.
    double rival_clear_support = 0.5;
    double track_unseen_support = 0.1;
    int rival_clear_to_switch = 1;
    // ...and no detection is such a rival whose groove's alternative (a barely seen edge where
    // its bevel's facing edge would be, Measurement::groove_alternative_px) lies where the
    // track's groove is, within agree_px: it found the track's own groove structure from its far
    // side (a bevel washed out by a glare, its far edge at a kerf; seed 3, sweep sequence 23).
    // false: such a detection is a rival like any other.
    bool alternative_is_own = true;
    // While acquiring, the pair waiting for its repeat, searched again near where it was, is
    // ranked against the fresh detection by the confidences a frame-wide detection would give it
    // (its `tracked` and `moved_px` features at 0) where its less sure line has no pixel of its
    // own (coverage under unseen_coverage): a narrowed search's withheld probabilities carry
    // what running tracks showed on the training set, and a pair shifted by one line, its groove
    // on plain plate, outranked the right pair on that alone and started the track (seed 3,
    // sweep sequence 289). Elsewhere the narrowed search's own confidences rank it: ranked
    // frame-wide everywhere, the right waiting pair lost to a shifted fresh one (seed 2, 53: 30
    // to 22). false: always by its own confidences.
    bool rank_pending_frame_wide = true;
};

struct EngineStats {
    std::uint64_t frames = 0;
    std::uint64_t frames_detecting = 0, frames_tracking = 0, frames_lost = 0;
    std::uint64_t redetections = 0;        // full detections run after the first lock (all causes)
    std::uint64_t relocks = 0;             // tracks replaced by a disagreeing periodic re-detection
    std::uint64_t held = 0;                // frames held on the motion model (ambiguous evidence)
    std::uint64_t rescues = 0;             // same-frame re-detections after a tracked frame failed its checks
    std::uint64_t rescued = 0;             // ... of which found the pair (reported instead of the track)
};

// Everything a TrackingEngine carries from one frame to the next (not its configuration).
// Saved before a frame and restored into an engine built with the same configuration, the
// engine gives bit-identical results from that frame on: a recording starts with the live
// engine's state, so its replay reproduces what was published (docs/operations.md).
struct EngineState {
    EngineMode mode = EngineMode::kDetecting;
    EngineStats stats;
    int poor = 0, since_redetect = 0, disagree = 0, spacing_disagree = 0;
    bool change_over_healthy = false;
    double lik_ref = 0;
    bool lik_ref_valid = false;
    bool pending_valid = false;   // an unsure detection waiting for its repeat (acquire())
    bool pending_supported = false;
    int pending_run = 0;
    LinePairModel pending;
    int rival_run = 0;                  // a refused detection's repeats (most_likely())
    std::array<double, 2> rival_off{};  // its offsets from the track's prediction
    std::array<std::uint64_t, 4> rng{};
    std::vector<double> tracker;  // the particle filter, flattened (its own layout)
};

// What the checks saw on the last tracked frame (tests and diagnostics).
struct TrackDiagnostics {
    LinePairModel prediction;              // motion model alone
    double search_range_px = 0;            // +- of the narrowed search
    double log_lik = 0, log_lik_ref = 0;   // best particle's likelihood, and its recent level
    bool likelihood_drop = false, at_edge = false, rescued = false;
    Measurement tracked;                   // this frame's narrowed-search measurement, if one ran
};

class TrackingEngine {
public:
    TrackingEngine(const DetectorConfig& det, const TrackingConfig& trk);
    ~TrackingEngine();
    TrackingEngine(const TrackingEngine&) = delete;
    TrackingEngine& operator=(const TrackingEngine&) = delete;

    // travel_mm: plate travel since the previous frame (<0: the configured default).
    // clock: optional, only to fill Measurement::stage_ms.
    Measurement process(const cv::Mat& gray, std::uint64_t frame_id, double travel_mm = -1,
                        const StageClock* clock = nullptr);
    void reset();  // forget the track (a PLC "force re-detect")

    // The state before the next frame (a few kB: the particles); cheap enough for every frame.
    EngineState save_state() const;
    // Continues from a saved state; false (and nothing changed) when `s` does not fit this
    // engine (a particle vector of another layout).
    bool restore_state(const EngineState& s);

    EngineMode mode() const { return mode_; }
    const EngineStats& stats() const { return stats_; }
    const TrackDiagnostics& diagnostics() const { return diag_; }

private:
    // Where a tracked frame's report came from.
    enum class Source : std::uint8_t { kMeasured, kDetected, kHeld, kPredicted };
    // The narrowed search on this frame and its checks; on failure a full detection of the
    // same frame (or `detection`, when the caller already ran one).
    Measurement from_track(const cv::Mat& gray, std::uint64_t frame_id, StageTimes& times,
                           const Measurement* detection, Source& source);
    // The particle filter on this frame's edges near `predicted` (within `margin_px`) into
    // `est`; false when the frame is not usable.
    bool filter_on_frame(const cv::Mat& gray, std::uint64_t frame_id, const LinePairModel& predicted, double margin_px,
                         StageTimes& times, TrackEstimate& est);
    // The checks of the narrowed search's result `m` (diag_'s likelihood_drop and at_edge);
    // returns whether a poorly seen line jumped away from the cloud's estimate.
    bool check_track(const Measurement& m, const TrackEstimate& est, const LinePairModel& predicted, double range_px);
    // A tracked frame that failed its checks: the same frame's detection (`detection`, or
    // a new one) if it is sure, else the most likely of it, `m` and the prediction. `slid`:
    // `m` changed the spacing (a spacing change must repeat before it is believed).
    Measurement rescue(const cv::Mat& gray, std::uint64_t frame_id, StageTimes& times, const Measurement* detection,
                       const Measurement& m, const LinePairModel& predicted, bool jumped, bool slid, Source& source);
    // Neither the measurement `m` nor the detection `d` is sure: whichever of them and the
    // prediction is most likely right.
    Measurement most_likely(const cv::Mat& gray, std::uint64_t frame_id, const LinePairModel& predicted,
                            const Measurement& m, const Measurement& d, bool jumped, Source& source);
    // One frame in each mode: tracking (predict, measure, update the track) ...
    Measurement track_frame(const cv::Mat& gray, std::uint64_t frame_id, double travel_mm, StageTimes& times);
    // ... the periodic full re-detection while tracking, against the track's own measurement ...
    Measurement periodic_redetection(const cv::Mat& gray, std::uint64_t frame_id, StageTimes& times, Source& source,
                                     bool& relocked);
    // ... what the tracked frame's report teaches the track (or that it is lost) ...
    void update_track(const Measurement& out, Source source, bool relocked);
    // ... and detecting or lost: a full detection, which starts a track when it is sure.
    Measurement acquire(const cv::Mat& gray, std::uint64_t frame_id, StageTimes& times);
    Measurement full_detection(const cv::Mat& gray, std::uint64_t frame_id, StageTimes& times);
    bool seen(const Measurement& m) const;
    bool agrees(const LinePairModel& a, const LinePairModel& b, double px) const;
    // `now` is the pair `before` on the next frame: both lines moved by no more than the
    // narrowed search follows in a frame (max_search_px), and their spacing, at the top,
    // middle and bottom rows, within agree_px (the lines are parallel on the plate).
    bool repeats(const LinePairModel& now, const LinePairModel& before) const;
    double max_offset_diff(const LinePairModel& a, const LinePairModel& b) const;
    // The spacing of `a` differs from `b`'s by more than px (or share of b's, if larger) at
    // the top, middle or bottom row; spacing_jumps() and repeats() ask it with their bounds.
    bool spacing_differs(const LinePairModel& a, const LinePairModel& b, double px, double share) const;
    bool spacing_jumps(const LinePairModel& a, const LinePairModel& b) const;
    void start_track(const LinePairModel& m, double surprise_px = 0);

    DetectorConfig det_cfg_;
    TrackingConfig cfg_;
    GrooveDetector detector_;
    std::unique_ptr<ParticleTracker> tracker_;
    std::unique_ptr<LikelihoodMap> map_;
    Rng rng_;
    EngineMode mode_ = EngineMode::kDetecting;
    EngineStats stats_;
    TrackDiagnostics diag_;
    int poor_ = 0, since_redetect_ = 0, disagree_ = 0, spacing_disagree_ = 0;
    bool change_over_healthy_ = false;  // the spacing change being counted began over a healthy track
    double lik_ref_ = 0;
    bool lik_ref_valid_ = false;
    // Acquiring: the last frame's unsure detection (both lines supported, or one sure) that
    // a repeat of the same pair confirms (acquire()); whether both were supported, and how
    // many frames before it the pair repeated in a row.
    bool pending_valid_ = false, pending_supported_ = false;
    int pending_run_ = 0;
    LinePairModel pending_;
    // A detection refused for its spacing or distance, not less likely than the track, that
    // repeats frame after frame (most_likely()); rival_before_ is the run on the frame before.
    int rival_run_ = 0, rival_before_ = 0;
    std::array<double, 2> rival_off_{};  // its offsets from the track's prediction, mid-image
    bool switch_to_rival_ = false;       // this frame's report is that rival: a relock
    double mu_px_ = 0, sigma_px_ = 1, px_scale_ = 1;
    const StageClock* clock_ = nullptr;  // this frame's, may be null
};

}  // namespace seamtrack::vision
