// The real-time pipeline: the source's acquisition thread hands the newest
// frame to one engine thread (a slow engine drops old frames, never queues
// them); the engine thread runs the vision engine and publishes each result,
// stamped with capture and processing time, to the Modbus register bank, the
// metrics and the snapshot/status views; a supervisor thread watches the
// engine (stall = fault) and the camera (lost = not connected, not valid) so a
// stopped flow never leaves an old value looking fresh. PLC commands arrive
// from the Modbus thread through on_command(). Every time it reads comes from
// one injected clock (clock/clock.hpp): the steady clock in the service, a
// fake one in tests, so stall, staleness and camera loss are tested without
// waiting for real time to pass.
#pragma once

#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "clock/clock.hpp"
#include "clock/steady_clock.hpp"
#include "protocol/commands.hpp"
#include "protocol/measurement.hpp"
#include "protocol/server.hpp"
#include "service/daemon/frame_undistorter.hpp"
#include "service/daemon/latest_frame_slot.hpp"
#include "service/daemon/metrics.hpp"
#include "service/daemon/published_measurement.hpp"
#include "service/daemon/spacing_check.hpp"
#include "service/daemon/supervisor_policy.hpp"
#include "service/sources/frame_source.hpp"
#include "vision/groove_detector.hpp"
#include "vision/tracking_engine.hpp"

namespace seamtrack::service {

// One job as the engine thread applies it (service/config JobConfig, resolved).
struct PipelineJob {
    std::string name = "default";
    double expected_spacing_mm = 35.0;
    double spacing_sigma_rel = 0.12;
    double torch_row = -1;
    double min_confidence = 0.5;
    bool engraved_only = false;  // groove: engraved (the bevel facing-edge search off)
    // line_order left: the frame is flipped horizontally before the engine (whose
    // geometry's cx is mirrored) and the results are mapped back to the camera's image.
    bool mirrored = false;
};

struct PipelineConfig {
    vision::DetectorConfig detector;  // the camera and the detector's knobs; a job sets its own prior and torch row
    // The jobs the PLC may select (register 70); empty = one job from detector and min_confidence.
    std::vector<PipelineJob> jobs;
    vision::TrackingConfig tracking;
    double min_confidence = 0.5;                   // both lines at least this for "found" (valid)
    SpacingCheckConfig spacing_check;              // the spacing self-check (calibration warning)
    std::chrono::milliseconds stall_limit{500};    // one frame longer than this = engine stalled (fault)
    std::chrono::milliseconds stale_limit{200};    // as the Modbus server's: older results are not valid
    std::chrono::milliseconds supervisor_period{10};
    // The camera streams but the source has thrown away every frame (incomplete,
    // wrong size or format) for this long: the last result is flagged as fault.
    std::chrono::milliseconds bad_frames_limit{100};
    std::chrono::milliseconds history_period{100};
    std::size_t history_size = 300;                // 30 s at 10 Hz
    std::size_t latency_window = 1000;             // results kept for the p50/p99 in /status
};

// The newest frame with what the engine made of it (for /snapshot.jpg).
struct SnapshotData {
    cv::Mat gray;
    vision::Measurement result;
    protocol::Measurement published;
    double processing_ms = 0;
    // What a recording needs to replay this frame exactly (recording.sequences_dir): the id
    // and travel the engine was given, its spacing prior, whether it was reset just before
    // (a PLC re-detect), and its state before the frame (only while a recorder asks for it).
    std::uint64_t engine_frame_id = 0;
    double travel_mm = -1;
    double engine_spacing_mm = 0;
    bool engine_reset = false;
    std::shared_ptr<const vision::EngineState> engine_before;
};

struct HistorySample {
    SteadyTime t;
    double groove_mm = 0, calibration_mm = 0;  // NaN when not valid
    double confidence = 0;                      // the lower of the two lines
    bool valid = false;
};

// Everything /status shows, copied at one moment.
struct PipelineStatus {
    std::optional<protocol::Measurement> last;  // newest published result
    bool valid = false;                         // as the Modbus valid bit now
    double age_ms = -1;                         // of the newest result; -1 = none yet
    bool enabled = true;
    bool stalled = false;
    double camera_fps = 0, engine_fps = 0;
    double latency_last_ms = 0, latency_p50_ms = 0, latency_p99_ms = 0;
    std::uint64_t frames_processed = 0, frames_superseded = 0;
    std::uint64_t frames_rejected = 0;          // frames the engine refused (wrong size or type)
    std::uint64_t plc_redetects = 0;            // PLC "force re-detect" pulses applied
    double expected_spacing_mm = 0;             // the engine's spacing prior now
    SpacingCheckState spacing;                  // the spacing self-check
    std::uint16_t job = 0;                      // the active job (register 27 of the newest result)
    std::string job_name;
    bool job_mirrored = false;
    std::string fault;                          // why results are flagged as fault now ("" = none)
    vision::EngineStats engine;
    SourceStats camera;
    std::vector<HistorySample> history;
};

class Pipeline {
public:
    // `clock` gives every time the pipeline reads (stage times, latency, age, stall); the
    // frames' capture times must come from the same clock.
    Pipeline(PipelineConfig cfg, FrameSource& source, protocol::Server& server, Metrics& metrics,
             std::shared_ptr<const Clock> clock = steady_clock());
    ~Pipeline();
    Pipeline(const Pipeline&) = delete;
    Pipeline& operator=(const Pipeline&) = delete;

    void start();  // starts the engine and supervisor threads, then the source
    void stop();   // stops the source, then the threads; idempotent

    void on_command(const protocol::Command& c);  // any thread; must not block

    std::shared_ptr<const SnapshotData> snapshot() const;
    PipelineStatus status() const;
    bool healthy() const;  // engine thread alive and not stalled (the systemd watchdog pings on this)

    // Called on the engine thread after each result is published (snap null for a
    // refused frame) with its valid bit; must not block. Set before start().
    using ResultObserver = std::function<void(const std::shared_ptr<const SnapshotData>&, bool valid)>;
    void set_result_observer(ResultObserver observer) { observer_ = std::move(observer); }

    // Save the engine's state before every frame into SnapshotData::engine_before (a few kB
    // copied on the engine thread) while `on` returns true; set before start().
    void set_engine_state_wanted(std::function<bool()> on) { state_wanted_ = std::move(on); }

    // Fault injection for tests: the engine thread waits this long (on the pipeline's
    // clock) on its next frame.
    void inject_engine_stall(std::chrono::milliseconds d) { stall_injection_ms_.store(d.count()); }

private:
    void engine_loop();
    void supervisor_loop();
    void process(Frame& f);
    std::string geometry_mismatch(const Frame& f) const;  // "" = the frame fits the configured camera
    void reject(const Frame& f, const std::string& why);
    void wait_out_injected_stall(SteadyTime t0);
    bool apply_plc_commands();  // true when the engine was reset or rebuilt
    double travel_since_last_frame(const Frame& f);  // mm, or -1 = the configured default
    FrameStamp next_stamp(const Frame& f);
    struct FrameInputs {  // what the engine was given for the frame (SnapshotData)
        double travel_mm = -1;
        bool engine_reset = false;
        std::shared_ptr<const vision::EngineState> before;
    };
    double publish(const Frame& f, const vision::Measurement& m, protocol::Measurement& p, double engine_ms,
                   const vision::EngineStats& stats, FrameInputs inputs);  // returns the latency in s
    void notify_observer(bool valid);
    void rebuild_engine(double spacing_mm);
    const PipelineJob& active_job() const { return cfg_.jobs[active_job_]; }
    bool result_valid(const protocol::Measurement& m, SteadyTime now) const;
    std::optional<SteadyTime> busy_since() const;
    void log_camera_change(const SourceStats& cam, bool& was_connected) const;
    void apply_verdict(const SupervisorVerdict& v, const SourceStats& cam);
    void update_slow_views(SteadyTime now, bool stalled, const SourceStats& cam);

    PipelineConfig cfg_;
    FrameSource& source_;
    protocol::Server& server_;
    Metrics& metrics_;
    std::shared_ptr<const Clock> clock_;
    LatestFrameSlot slot_;

    // Engine thread only.
    FrameUndistorter undistorter_;  // inactive (no maps) without lens distortion
    std::unique_ptr<vision::TrackingEngine> engine_;
    std::size_t active_job_ = 0;
    cv::Mat flipped_;  // the mirrored job's frame as the engine sees it
    double engine_spacing_mm_ = 0;
    std::uint32_t seen_redetect_ = 0, seen_reset_ = 0;
    std::optional<SteadyTime> prev_capture_;
    std::deque<SteadyTime> recent_captures_;  // last second, for engine_fps_
    std::uint64_t sequence_ = 0;
    vision::EngineStats stats_offset_{};  // "reset counters" subtracts this
    SpacingCheck spacing_check_;

    ResultObserver observer_;
    std::function<bool()> state_wanted_;

    // PLC commands (Modbus thread -> engine thread).
    std::atomic<bool> enabled_{true};
    std::atomic<std::uint32_t> redetect_requests_{0}, reset_requests_{0};
    std::atomic<std::uint32_t> travel_speed_mm_s_{0};
    std::atomic<std::uint32_t> expected_spacing_x100_{0};
    std::atomic<std::uint32_t> job_requested_{0};
    std::atomic<std::uint32_t> job_now_{0};  // active_job_, for status()

    // Engine health.
    std::atomic<std::int64_t> busy_since_ns_{0};  // clock ns when the current frame began; 0 = idle
    std::atomic<bool> engine_alive_{false};
    std::atomic<bool> stalled_{false};
    std::atomic<std::int64_t> stall_injection_ms_{0};

    // Shared views (guarded by view_mutex_).
    mutable std::mutex view_mutex_;
    std::shared_ptr<const SnapshotData> snapshot_;
    std::optional<protocol::Measurement> last_;
    std::deque<double> latencies_ms_;
    std::deque<HistorySample> history_;
    double engine_fps_ = 0;
    std::uint64_t frames_processed_ = 0;
    std::uint64_t frames_rejected_ = 0;
    std::atomic<std::uint64_t> plc_redetects_{0};
    std::atomic<double> spacing_now_mm_{0};
    std::string fault_;  // frame fault reason of the newest frame
    vision::EngineStats engine_stats_{};
    SpacingCheckState spacing_state_;
    SourceStats camera_stats_;

    std::atomic<bool> stop_{false};
    std::thread engine_thread_, supervisor_thread_;
    bool running_ = false;
};

}  // namespace seamtrack::service
