// The engine's modes and the switch between them (detecting, tracking, lost):
// detection initialises a particle filter; while tracking, the filter's
// prediction narrows the detector's search (the paper's speed-up); a track
// whose evidence stays poor is dropped and detection runs again; periodic
// re-detections that disagree with a healthy track are not blindly accepted.
#pragma once

#include <cstdint>

#include <opencv2/core/mat.hpp>

#include "vision/groove_detector.hpp"
#include "vision/measurement.hpp"
#include "vision/particle_tracker.hpp"
#include "vision/random.hpp"

namespace seamtrack::vision {

struct TrackingConfig {
    ParticleOptions particles;
    double travel_mm_per_frame = 1.5;  // default motion per frame (datasets: travel_mm_per_frame)
    double accept_conf = 0.5;          // a line pair is "seen" when both confidences reach this
    int lost_after = 6;                // consecutive poor frames before the track is dropped
    int redetect_every = 30;           // frames between full re-detections while tracking
    int disagree_to_switch = 3;        // consecutive confident disagreeing re-detections to re-lock
    double agree_px = 3.0;             // re-detection agrees when both offsets are within this
    double max_search_px = 8.0;        // bounds of the narrowed search range
    double min_search_px = 2.5;
    double jump_px = 2.5;              // a poorly seen line moving more than this is not followed
};

struct EngineStats {
    std::uint64_t frames = 0;
    std::uint64_t frames_detecting = 0, frames_tracking = 0, frames_lost = 0;
    std::uint64_t redetections = 0;        // full detections run after the first lock
    std::uint64_t relocks = 0;             // tracks replaced by a disagreeing re-detection
    std::uint64_t held = 0;                // frames held on the motion model (ambiguous evidence)
};

class TrackingEngine {
public:
    TrackingEngine(const DetectorConfig& det, const TrackingConfig& trk);

    // travel_mm: plate travel since the previous frame (<0: the configured default).
    // clock: optional, only to fill Measurement::stage_ms.
    Measurement process(const cv::Mat& gray, std::uint64_t frame_id, double travel_mm = -1,
                        const StageClock* clock = nullptr);
    void reset();  // forget the track (a PLC "force re-detect")

    EngineMode mode() const { return mode_; }
    const EngineStats& stats() const { return stats_; }

private:
    Measurement from_track(const cv::Mat& gray, std::uint64_t frame_id, double travel_mm, StageTimes& times);
    bool seen(const Measurement& m) const;
    bool agrees(const LinePairModel& a, const LinePairModel& b) const;

    DetectorConfig det_cfg_;
    TrackingConfig cfg_;
    GrooveDetector detector_;
    ParticleTracker tracker_;
    LikelihoodMap map_;
    Rng rng_;
    EngineMode mode_ = EngineMode::kDetecting;
    EngineStats stats_;
    int poor_ = 0, since_redetect_ = 0, disagree_ = 0;
    bool held_ = false;  // this frame: line seen but ambiguous, track held
    double mu_px_ = 0, sigma_px_ = 1;
    const StageClock* clock_ = nullptr;  // this frame's, may be null
};

}  // namespace seamtrack::vision
