#include "service/daemon/pipeline.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <spdlog/spdlog.h>
#include <opencv2/core.hpp>
#include <opencv2/core/utility.hpp>

#include "service/daemon/mirrored_setup.hpp"

namespace seamtrack::service {

namespace {

using namespace std::chrono_literals;

std::int64_t to_ns(SteadyTime t) {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(t.time_since_epoch()).count();
}
double ms_between(SteadyTime a, SteadyTime b) { return std::chrono::duration<double, std::milli>(b - a).count(); }

vision::EngineStats minus(const vision::EngineStats& a, const vision::EngineStats& b) {
    vision::EngineStats d;
    d.frames = a.frames - b.frames;
    d.frames_detecting = a.frames_detecting - b.frames_detecting;
    d.frames_tracking = a.frames_tracking - b.frames_tracking;
    d.frames_lost = a.frames_lost - b.frames_lost;
    d.redetections = a.redetections - b.redetections;
    d.relocks = a.relocks - b.relocks;
    d.held = a.held - b.held;
    return d;
}

double quantile(std::vector<double> v, double q) {
    if (v.empty()) return 0;
    const auto k = static_cast<std::size_t>(std::min<double>(v.size() - 1, std::floor(q * v.size())));
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
    return v[k];
}

}  // namespace

Pipeline::Pipeline(PipelineConfig cfg, FrameSource& source, protocol::Server& server, Metrics& metrics,
                   std::shared_ptr<const Clock> clock)
    : cfg_(std::move(cfg)),
      source_(source),
      server_(server),
      metrics_(metrics),
      clock_(std::move(clock)),
      undistorter_(cfg_.detector.camera),
      spacing_check_(cfg_.spacing_check) {
    if (!clock_) throw std::invalid_argument("Pipeline: null clock");
    if (cfg_.jobs.empty()) {
        PipelineJob j;
        j.expected_spacing_mm = cfg_.detector.line_spacing_mm;
        j.spacing_sigma_rel = cfg_.detector.spacing_sigma_rel;
        j.torch_row = cfg_.detector.torch_row;
        j.min_confidence = cfg_.min_confidence;
        cfg_.jobs.push_back(j);
    }
    rebuild_engine(active_job().expected_spacing_mm);
}

Pipeline::~Pipeline() { stop(); }

void Pipeline::rebuild_engine(double spacing_mm) {
    const PipelineJob& job = active_job();
    vision::DetectorConfig det = cfg_.detector;
    det.line_spacing_mm = spacing_mm;
    det.spacing_sigma_rel = job.spacing_sigma_rel;
    det.torch_row = job.torch_row;
    if (job.engraved_only) det.max_bevel_width_mm = 0;
    if (job.mirrored) det.camera.cx = mirror_cx(det.camera);
    engine_ = std::make_unique<vision::TrackingEngine>(det, cfg_.tracking);
    engine_spacing_mm_ = spacing_mm;
    spacing_now_mm_ = spacing_mm;
    stats_offset_ = {};
    spacing_check_.reset();  // a new prior: a new window
}

void Pipeline::start() {
    if (running_) return;
    stop_ = false;
    slot_.reopen();
    engine_thread_ = std::thread([this] { engine_loop(); });
    supervisor_thread_ = std::thread([this] { supervisor_loop(); });
    try {
        source_.start([this](Frame&& f) {
            const std::uint64_t id = f.camera_frame_id;
            const std::int64_t busy = busy_since_ns_;
            if (slot_.put(std::move(f), busy == 0))
                spdlog::debug("hand-off: frame {} replaced an unprocessed one (engine busy for {:.1f} ms)", id,
                              busy ? (to_ns(clock_->now()) - busy) / 1e6 : 0.0);
        });
    } catch (...) {
        stop_ = true;
        slot_.close();
        engine_thread_.join();
        supervisor_thread_.join();
        throw;
    }
    running_ = true;
}

void Pipeline::stop() {
    if (!running_) return;
    source_.stop();
    stop_ = true;
    slot_.close();
    if (engine_thread_.joinable()) engine_thread_.join();
    if (supervisor_thread_.joinable()) supervisor_thread_.join();
    running_ = false;
}

void Pipeline::on_command(const protocol::Command& c) {
    switch (c.kind) {
        case protocol::CommandKind::kEnable: enabled_ = c.value != 0; break;
        case protocol::CommandKind::kForceRedetect: ++redetect_requests_; break;
        case protocol::CommandKind::kResetCounters: ++reset_requests_; break;
        case protocol::CommandKind::kTravelSpeed: travel_speed_mm_s_ = c.value; break;
        case protocol::CommandKind::kExpectedSpacing: expected_spacing_x100_ = c.value; break;
        case protocol::CommandKind::kPlcHeartbeat: break;  // echoed by the server itself
        case protocol::CommandKind::kJob: job_requested_ = c.value; break;  // range-checked by the server
    }
}

void Pipeline::engine_loop() {
    engine_alive_ = true;
    while (!stop_) {
        std::optional<Frame> f = slot_.take(std::chrono::milliseconds(50));
        if (!f) continue;
        process(*f);
    }
    engine_alive_ = false;
}

bool Pipeline::result_valid(const protocol::Measurement& m, SteadyTime now) const {
    return m.found && m.camera_connected && !m.fault && now - m.capture_time <= cfg_.stale_limit &&
           std::isfinite(m.groove_offset_mm) && std::isfinite(m.calibration_offset_mm);
}

std::optional<SteadyTime> Pipeline::busy_since() const {
    const std::int64_t busy = busy_since_ns_;
    if (busy == 0) return std::nullopt;
    return SteadyTime{std::chrono::duration_cast<SteadyTime::duration>(std::chrono::nanoseconds(busy))};
}

FrameStamp Pipeline::next_stamp(const Frame& f) {
    return FrameStamp{++sequence_, static_cast<std::uint32_t>(f.camera_frame_id), f.capture_time};
}

std::string Pipeline::geometry_mismatch(const Frame& f) const {
    const int W = cfg_.detector.camera.width, H = cfg_.detector.camera.height;
    if (!f.gray.empty() && f.gray.type() == CV_8UC1 && f.gray.cols == W && f.gray.rows == H) return "";
    return "frame " + std::to_string(f.gray.cols) + "x" + std::to_string(f.gray.rows) +
           (f.gray.empty() || f.gray.type() == CV_8UC1 ? "" : " not 8-bit grey") +
           " does not match the configured geometry " + std::to_string(W) + "x" + std::to_string(H);
}

void Pipeline::reject(const Frame& f, const std::string& why) {
    // Published as a fault with nothing found: the PLC sees a fresh "not valid, fault", not silence.
    protocol::Measurement p = refused_frame(next_stamp(f));
    p.job = static_cast<std::uint16_t>(active_job_);
    std::lock_guard lock(view_mutex_);
    if (fault_ != why) spdlog::error("engine: frame refused: {}", why);
    fault_ = why;
    ++frames_rejected_;
    p.fps = engine_fps_;
    server_.publish(p);
    last_ = p;
    if (observer_) observer_(nullptr, false);
}

void Pipeline::wait_out_injected_stall(SteadyTime t0) {
    const std::int64_t stall = stall_injection_ms_.exchange(0);
    if (stall <= 0) return;
    // On the pipeline's clock, so with a fake clock the test decides when the stall ends.
    const SteadyTime until = t0 + std::chrono::milliseconds(stall);
    for (SteadyTime now = clock_->now(); now < until && !stop_; now = clock_->now())
        std::this_thread::sleep_for(std::min<SteadyTime::duration>(until - now, 10ms));
}

// PLC commands, applied between frames.
bool Pipeline::apply_plc_commands() {
    bool reset = false;
    const std::uint32_t spacing_x100 = expected_spacing_x100_;
    if (const std::uint32_t job = job_requested_; job != active_job_ && job < cfg_.jobs.size()) {
        // A new job: a new engine, so nothing of the old job's track is carried over.
        active_job_ = job;
        job_now_ = job;
        const double spacing = spacing_x100 ? spacing_x100 / 100.0 : active_job().expected_spacing_mm;
        spdlog::info("engine: job {} \"{}\" loaded by the PLC (spacing {:.2f} mm{}), re-detecting", job,
                     active_job().name, spacing, active_job().mirrored ? ", mirrored" : "");
        rebuild_engine(spacing);
    }
    const double spacing = spacing_x100 ? spacing_x100 / 100.0 : active_job().expected_spacing_mm;
    if (spacing != engine_spacing_mm_) {
        spdlog::info("engine: expected spacing now {:.2f} mm, re-detecting", spacing);
        rebuild_engine(spacing);
        reset = true;
    }
    if (const std::uint32_t r = redetect_requests_; r != seen_redetect_) {
        seen_redetect_ = r;
        engine_->reset();
        ++plc_redetects_;
        reset = true;
        spdlog::info("engine: re-detect requested by the PLC");
    }
    if (const std::uint32_t r = reset_requests_; r != seen_reset_) {
        seen_reset_ = r;
        stats_offset_ = engine_->stats();
    }
    return reset;
}

double Pipeline::travel_since_last_frame(const Frame& f) {
    double travel_mm = -1;  // the configured default per frame
    if (const std::uint32_t speed = travel_speed_mm_s_; speed > 0 && prev_capture_) {
        const double dt = std::chrono::duration<double>(f.capture_time - *prev_capture_).count();
        if (dt > 0 && dt < 1.0) travel_mm = speed * dt;
    }
    prev_capture_ = f.capture_time;
    return travel_mm;
}

void Pipeline::process(Frame& f) {
    const SteadyTime t0 = clock_->now();
    if (const std::string why = geometry_mismatch(f); !why.empty()) {
        reject(f, why);
        return;
    }
    busy_since_ns_ = to_ns(t0);
    wait_out_injected_stall(t0);
    FrameInputs in;
    in.engine_reset = apply_plc_commands();
    // A replayed recording (file source) carries the live engine's state and inputs.
    // Its counters stay this engine's (they only count; the metrics mirror them).
    if (f.engine_state) {
        vision::EngineState s = *f.engine_state;
        s.stats = engine_->stats();
        if (!engine_->restore_state(s))
            spdlog::error("engine: the recording's engine state does not fit this engine; replay not exact");
    }
    if (f.engine_reset) engine_->reset();
    const double travel_mm = f.travel_mm >= 0 ? f.travel_mm : travel_since_last_frame(f);
    in.travel_mm = travel_mm;
    if (state_wanted_ && state_wanted_()) in.before = std::make_shared<vision::EngineState>(engine_->save_state());
    // The engine, the snapshot and the recording see the corrected frame (the overlay is
    // drawn on the image the lines were found in; a recording replays without distortion).
    if (undistorter_.active()) f.gray = undistorter_.apply(f.gray);

    const PipelineJob& job = active_job();
    vision::Measurement m;
    if (job.mirrored) {
        // Mirrored setup: the engine sees the groove right of the calibration line, as it expects.
        cv::flip(f.gray, flipped_, 1);
        m = mirror_measurement(engine_->process(flipped_, f.sequence, travel_mm, clock_.get()), f.gray.cols);
    } else {
        m = engine_->process(f.gray, f.sequence, travel_mm, clock_.get());
    }
    const double engine_ms = ms_between(t0, clock_->now());

    protocol::Measurement p = to_published(m, next_stamp(f), enabled_, job.min_confidence);
    p.job = static_cast<std::uint16_t>(active_job_);
    // Steady tracking only: a detection's spacing is pulled towards the prior it searched with.
    if (p.found && m.mode == vision::EngineMode::kTracking) spacing_check_.add(m.spacing_mm, engine_spacing_mm_);
    const vision::EngineStats stats = minus(engine_->stats(), stats_offset_);
    const double latency_s = publish(f, m, p, engine_ms, stats, std::move(in));
    metrics_.frame_processed(m.stage_ms, engine_ms, latency_s);
    const bool valid = p.found && result_valid(p, clock_->now());
    metrics_.set_result(valid, m.mode, m.confidence, m.offset_mm);
    notify_observer(valid);
    busy_since_ns_ = 0;
}

// Publishes to the register bank and updates the views, under the view lock.
double Pipeline::publish(const Frame& f, const vision::Measurement& m, protocol::Measurement& p, double engine_ms,
                         const vision::EngineStats& stats, FrameInputs inputs) {
    std::lock_guard lock(view_mutex_);
    p.fps = engine_fps_;
    p.latency_ms = ms_between(f.capture_time, clock_->now());
    server_.publish(p);
    const double latency_s = std::chrono::duration<double>(clock_->now() - f.capture_time).count();
    last_ = p;
    auto snap = std::make_shared<SnapshotData>();
    snap->gray = f.gray;  // the frame is ours alone: shared, not copied
    snap->result = m;
    snap->published = p;
    snap->processing_ms = engine_ms;
    snap->engine_frame_id = f.sequence;
    snap->travel_mm = inputs.travel_mm;
    snap->engine_spacing_mm = engine_spacing_mm_;
    snap->engine_reset = inputs.engine_reset || f.engine_reset;
    snap->engine_before = std::move(inputs.before);
    snapshot_ = std::move(snap);
    latencies_ms_.push_back(latency_s * 1000.0);
    if (latencies_ms_.size() > cfg_.latency_window) latencies_ms_.pop_front();
    // Rate of processed frames over the last second of capture times; unknown (0) until
    // half a second is covered, so a burst at start is not reported as a high rate.
    recent_captures_.push_back(f.capture_time);
    while (recent_captures_.size() > 2 && recent_captures_.back() - recent_captures_.front() > 1s)
        recent_captures_.pop_front();
    const double span = std::chrono::duration<double>(recent_captures_.back() - recent_captures_.front()).count();
    engine_fps_ = span >= 0.5 ? (recent_captures_.size() - 1) / span : 0.0;
    ++frames_processed_;
    engine_stats_ = stats;
    spacing_state_ = spacing_check_.state();
    fault_.clear();
    return latency_s;
}

void Pipeline::notify_observer(bool valid) {
    if (!observer_) return;
    std::shared_ptr<const SnapshotData> snap;
    {
        std::lock_guard lock(view_mutex_);
        snap = snapshot_;
    }
    observer_(snap, valid);
}

void Pipeline::supervisor_loop() {
    SteadyTime next_slow = clock_->now();
    bool camera_was_connected = false;
    DeliveryWatch watch;
    watch.last_delivery = clock_->now();
    const SupervisorLimits limits{cfg_.stall_limit, cfg_.bad_frames_limit};
    while (!stop_) {
        std::this_thread::sleep_for(cfg_.supervisor_period);
        const SteadyTime now = clock_->now();
        const SourceStats cam = source_.stats();
        const SupervisorVerdict v = evaluate(cam, busy_since(), now, watch, limits);
        watch = v.watch;
        log_camera_change(cam, camera_was_connected);
        apply_verdict(v, cam);
        if (now >= next_slow) {
            next_slow = now + cfg_.history_period;
            update_slow_views(now, v.stalled, cam);
        }
    }
}

void Pipeline::log_camera_change(const SourceStats& cam, bool& was_connected) const {
    if (cam.connected == was_connected) return;
    if (cam.connected)
        spdlog::info("camera: streaming ({})", cam.description);
    else if (cam.state == SourceState::kStopped)
        spdlog::info("camera: stopped");
    else
        spdlog::warn("camera: {} ({})", to_string(cam.state), cam.last_error.empty() ? "no frames" : cam.last_error);
    was_connected = cam.connected;
}

void Pipeline::apply_verdict(const SupervisorVerdict& v, const SourceStats& cam) {
    // A flow that stopped must not leave the last result looking healthy: re-publish it
    // with the fault / camera bits the PLC should see (it is stale by then anyway).
    std::lock_guard lock(view_mutex_);
    // The stall flag and the fault bit of the last result change together (one lock),
    // so nobody sees "stalled" with a result that still looks valid.
    if (v.stalled != stalled_.exchange(v.stalled)) {
        if (v.stalled)
            spdlog::error("engine: stalled for more than {} ms on one frame; results flagged as fault",
                          cfg_.stall_limit.count());
        else
            spdlog::info("engine: running again");
    }
    if (last_) {
        const ResultFlagging r = flag_last_result(*last_, v);
        if (r.flagged_bad_frames) {
            fault_ = "camera delivers only unusable frames: " + cam.last_error;
            spdlog::error("engine: no usable frame for {} ms, results flagged as fault ({})", v.since_delivery.count(),
                          cam.last_error);
        }
        if (r.changed) server_.publish(*last_);
    }
    camera_stats_ = cam;
}

// Metrics mirrored from the source, engine and Modbus counters, and the /status history.
void Pipeline::update_slow_views(SteadyTime now, bool stalled, const SourceStats& cam) {
    PipelineStatus s = status();
    metrics_.update_camera(cam);
    metrics_.update_engine(s.engine, stalled, slot_.superseded());
    const protocol::CommandState cmd = server_.command_state();
    const double hb_age = cmd.plc_heartbeat_changed == SteadyTime{}
                              ? INFINITY
                              : std::chrono::duration<double>(now - cmd.plc_heartbeat_changed).count();
    metrics_.update_modbus(server_.counters(), hb_age);
    metrics_.set_rates(cam.frame_rate_hz, s.age_ms >= 0 && s.age_ms < 2000 ? s.engine_fps : 0.0);
    metrics_.set_spacing_check(s.spacing.mismatch, s.spacing.ratio);
    metrics_.set_job(s.job);
    if (s.last && !s.valid) {
        metrics_.set_result(false, to_engine_mode(s.last->mode),
                            {s.last->confidence_calibration, s.last->confidence_groove}, {NAN, NAN});
    }
    HistorySample h;
    h.t = now;
    h.valid = s.valid;
    if (s.last) {
        h.groove_mm = s.valid ? s.last->groove_offset_mm : NAN;
        h.calibration_mm = s.valid ? s.last->calibration_offset_mm : NAN;
        h.confidence = std::min(s.last->confidence_groove, s.last->confidence_calibration);
    } else {
        h.groove_mm = h.calibration_mm = NAN;
    }
    std::lock_guard lock(view_mutex_);
    history_.push_back(h);
    if (history_.size() > cfg_.history_size) history_.pop_front();
}

std::shared_ptr<const SnapshotData> Pipeline::snapshot() const {
    std::lock_guard lock(view_mutex_);
    return snapshot_;
}

bool Pipeline::healthy() const { return engine_alive_ && !stalled_; }

PipelineStatus Pipeline::status() const {
    PipelineStatus s;
    std::vector<double> lat;
    const SteadyTime now = clock_->now();
    {
        std::lock_guard lock(view_mutex_);
        s.last = last_;
        s.engine_fps = engine_fps_;
        s.frames_processed = frames_processed_;
        s.engine = engine_stats_;
        s.spacing = spacing_state_;
        s.camera = camera_stats_;
        s.frames_rejected = frames_rejected_;
        s.fault = fault_;
        s.stalled = stalled_;  // under the lock that also sets the fault bit of last_
        lat.assign(latencies_ms_.begin(), latencies_ms_.end());
        s.history.assign(history_.begin(), history_.end());
    }
    s.enabled = enabled_;
    s.plc_redetects = plc_redetects_;
    s.expected_spacing_mm = spacing_now_mm_;
    const std::uint32_t job = job_now_;
    s.job = static_cast<std::uint16_t>(job);
    s.job_name = cfg_.jobs[job].name;  // the list never changes after construction
    s.job_mirrored = cfg_.jobs[job].mirrored;
    if (s.stalled) s.fault = "engine stalled";
    s.camera_fps = s.camera.frame_rate_hz;
    s.frames_superseded = slot_.superseded();
    if (s.last) {
        s.age_ms = ms_between(s.last->capture_time, now);
        s.valid = enabled_ && result_valid(*s.last, now) && !s.stalled;  // as the Modbus valid bit: enable at once
    }
    if (!s.last || s.age_ms > 1000) s.engine_fps = 0;  // no recent frame: no rate, not the last one seen
    if (!lat.empty()) {
        s.latency_last_ms = lat.back();
        s.latency_p50_ms = quantile(lat, 0.5);
        s.latency_p99_ms = quantile(lat, 0.99);
    }
    return s;
}

}  // namespace seamtrack::service
