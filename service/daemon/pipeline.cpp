#include "service/daemon/pipeline.hpp"

#include <algorithm>
#include <cmath>

#include <opencv2/core/utility.hpp>
#include <spdlog/spdlog.h>

namespace seamtrack::service {

namespace {

using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;

std::int64_t to_ns(Clock::time_point t) {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(t.time_since_epoch()).count();
}
double ms_between(Clock::time_point a, Clock::time_point b) {
    return std::chrono::duration<double, std::milli>(b - a).count();
}

class SteadyStageClock final : public vision::StageClock {
public:
    double now_ms() const override {
        return std::chrono::duration<double, std::milli>(Clock::now().time_since_epoch()).count();
    }
};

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

protocol::Mode to_protocol(vision::EngineMode m) {
    switch (m) {
        case vision::EngineMode::kTracking: return protocol::Mode::tracking;
        case vision::EngineMode::kLost: return protocol::Mode::lost;
        default: return protocol::Mode::detecting;
    }
}

double quantile(std::vector<double> v, double q) {
    if (v.empty()) return 0;
    const auto k = static_cast<std::size_t>(std::min<double>(v.size() - 1, std::floor(q * v.size())));
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
    return v[k];
}

}  // namespace

Pipeline::Pipeline(PipelineConfig cfg, FrameSource& source, protocol::Server& server, Metrics& metrics)
    : cfg_(std::move(cfg)), source_(source), server_(server), metrics_(metrics) {
    rebuild_engine(cfg_.detector.line_spacing_mm);
}

Pipeline::~Pipeline() { stop(); }

void Pipeline::rebuild_engine(double spacing_mm) {
    vision::DetectorConfig det = cfg_.detector;
    det.line_spacing_mm = spacing_mm;
    engine_ = std::make_unique<vision::TrackingEngine>(det, cfg_.tracking);
    engine_spacing_mm_ = spacing_mm;
    spacing_now_mm_ = spacing_mm;
    stats_offset_ = {};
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
                              busy ? (to_ns(Clock::now()) - busy) / 1e6 : 0.0);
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
        case protocol::CommandKind::enable: enabled_ = c.value != 0; break;
        case protocol::CommandKind::force_redetect: ++redetect_requests_; break;
        case protocol::CommandKind::reset_counters: ++reset_requests_; break;
        case protocol::CommandKind::travel_speed: travel_speed_mm_s_ = c.value; break;
        case protocol::CommandKind::expected_spacing: expected_spacing_x100_ = c.value; break;
        case protocol::CommandKind::plc_heartbeat: break;  // echoed by the server itself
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

bool Pipeline::result_valid(const protocol::Measurement& m, Clock::time_point now) const {
    return m.found && m.camera_connected && !m.fault && now - m.capture_time <= cfg_.stale_limit &&
           std::isfinite(m.groove_offset_mm) && std::isfinite(m.calibration_offset_mm);
}

void Pipeline::reject(const Frame& f, const std::string& why) {
    // Published as a fault with nothing found: the PLC sees a fresh "not valid, fault", not silence.
    protocol::Measurement p;
    p.sequence = ++sequence_;
    p.frame_id = static_cast<std::uint32_t>(f.camera_frame_id);
    p.capture_time = f.capture_time;
    p.found = false;
    p.camera_connected = true;
    p.fault = true;
    p.calibration_offset_mm = p.groove_offset_mm = NAN;
    std::lock_guard lock(view_mutex_);
    if (fault_ != why) spdlog::error("engine: frame refused: {}", why);
    fault_ = why;
    ++frames_rejected_;
    p.fps = engine_fps_;
    server_.publish(p);
    last_ = p;
    if (observer_) observer_(nullptr, false);
}

void Pipeline::process(Frame& f) {
    static const SteadyStageClock stage_clock;
    const Clock::time_point t0 = Clock::now();
    const int W = cfg_.detector.camera.width, H = cfg_.detector.camera.height;
    if (f.gray.empty() || f.gray.type() != CV_8UC1 || f.gray.cols != W || f.gray.rows != H) {
        reject(f, "frame " + std::to_string(f.gray.cols) + "x" + std::to_string(f.gray.rows) +
                      (f.gray.empty() || f.gray.type() == CV_8UC1 ? "" : " not 8-bit grey") +
                      " does not match the configured geometry " + std::to_string(W) + "x" + std::to_string(H));
        return;
    }
    busy_since_ns_ = to_ns(t0);
    if (const std::int64_t stall = stall_injection_ms_.exchange(0); stall > 0)
        std::this_thread::sleep_for(std::chrono::milliseconds(stall));

    // PLC commands, applied between frames.
    const std::uint32_t spacing_x100 = expected_spacing_x100_;
    const double spacing = spacing_x100 ? spacing_x100 / 100.0 : cfg_.detector.line_spacing_mm;
    if (spacing != engine_spacing_mm_) {
        spdlog::info("engine: expected spacing now {:.2f} mm, re-detecting", spacing);
        rebuild_engine(spacing);
    }
    if (const std::uint32_t r = redetect_requests_; r != seen_redetect_) {
        seen_redetect_ = r;
        engine_->reset();
        ++plc_redetects_;
        spdlog::info("engine: re-detect requested by the PLC");
    }
    if (const std::uint32_t r = reset_requests_; r != seen_reset_) {
        seen_reset_ = r;
        stats_offset_ = engine_->stats();
    }
    double travel_mm = -1;  // the configured default per frame
    if (const std::uint32_t speed = travel_speed_mm_s_; speed > 0 && prev_capture_) {
        const double dt = std::chrono::duration<double>(f.capture_time - *prev_capture_).count();
        if (dt > 0 && dt < 1.0) travel_mm = speed * dt;
    }
    prev_capture_ = f.capture_time;

    const vision::Measurement m = engine_->process(f.gray, f.sequence, travel_mm, &stage_clock);
    const Clock::time_point t1 = Clock::now();
    const double engine_ms = ms_between(t0, t1);

    protocol::Measurement p;
    p.sequence = ++sequence_;
    p.frame_id = static_cast<std::uint32_t>(f.camera_frame_id);
    p.capture_time = f.capture_time;
    const bool enabled = enabled_;
    p.found = enabled && m.found && std::min(m.confidence[0], m.confidence[1]) >= cfg_.min_confidence;
    p.mode = to_protocol(m.mode);
    p.calibration_offset_mm = m.offset_mm[vision::kCalibration];
    p.groove_offset_mm = m.offset_mm[vision::kGroove];
    p.spacing_mm = m.spacing_mm;
    p.heading_deg = m.heading_deg;
    p.curvature_per_m = m.curvature_per_m;
    p.confidence_calibration = m.confidence[vision::kCalibration];
    p.confidence_groove = m.confidence[vision::kGroove];
    p.camera_connected = true;  // a frame just came from it
    p.fault = false;
    const vision::EngineStats stats = minus(engine_->stats(), stats_offset_);

    double latency_s;
    {
        std::lock_guard lock(view_mutex_);
        p.fps = engine_fps_;
        p.latency_ms = ms_between(f.capture_time, Clock::now());
        server_.publish(p);
        latency_s = std::chrono::duration<double>(Clock::now() - f.capture_time).count();
        last_ = p;
        auto snap = std::make_shared<SnapshotData>();
        snap->gray = f.gray;  // the frame is ours alone: shared, not copied
        snap->result = m;
        snap->published = p;
        snap->processing_ms = engine_ms;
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
        fault_.clear();
    }
    metrics_.frame_processed(m.stage_ms, engine_ms, latency_s);
    const bool valid = p.found && result_valid(p, Clock::now());
    metrics_.set_result(valid, m.mode, m.confidence, m.offset_mm);
    if (observer_) {
        std::shared_ptr<const SnapshotData> snap;
        {
            std::lock_guard lock(view_mutex_);
            snap = snapshot_;
        }
        observer_(snap, valid);
    }
    busy_since_ns_ = 0;
}

void Pipeline::supervisor_loop() {
    Clock::time_point next_slow = Clock::now();
    bool camera_was_connected = false;
    // Frames the source threw away (incomplete, wrong size or format) since it last delivered one.
    std::uint64_t seen_delivered = 0, bad_at_delivery = 0;
    Clock::time_point last_delivery = Clock::now();
    while (!stop_) {
        std::this_thread::sleep_for(cfg_.supervisor_period);
        const Clock::time_point now = Clock::now();
        const std::int64_t busy = busy_since_ns_;
        const bool stalled = busy != 0 && to_ns(now) - busy > std::chrono::nanoseconds(cfg_.stall_limit).count();
        SourceStats cam = source_.stats();
        const std::uint64_t bad = cam.rejected_frames + cam.stream_errors;
        if (cam.frames_delivered != seen_delivered || bad < bad_at_delivery) {
            seen_delivered = cam.frames_delivered;
            bad_at_delivery = bad;
            last_delivery = now;
        }
        // The camera streams, but only frames nobody can use: say "fault", not just "stale".
        const bool bad_frames_only = cam.connected && bad > bad_at_delivery && now - last_delivery > cfg_.bad_frames_limit;
        if (cam.connected != camera_was_connected) {
            if (cam.connected)
                spdlog::info("camera: streaming ({})", cam.description);
            else if (cam.state == SourceState::kStopped)
                spdlog::info("camera: stopped");
            else
                spdlog::warn("camera: {} ({})", to_string(cam.state),
                             cam.last_error.empty() ? "no frames" : cam.last_error);
            camera_was_connected = cam.connected;
        }
        {
            // A flow that stopped must not leave the last result looking healthy: re-publish it
            // with the fault / camera bits the PLC should see (it is stale by then anyway).
            std::lock_guard lock(view_mutex_);
            // The stall flag and the fault bit of the last result change together (one lock),
            // so nobody sees "stalled" with a result that still looks valid.
            if (stalled != stalled_.exchange(stalled)) {
                if (stalled)
                    spdlog::error("engine: stalled for more than {} ms on one frame; results flagged as fault",
                                  cfg_.stall_limit.count());
                else
                    spdlog::info("engine: running again");
            }
            if (last_) {
                bool changed = false;
                if (stalled && !last_->fault) {
                    last_->fault = true;
                    changed = true;
                }
                if (!cam.connected && last_->camera_connected) {
                    last_->camera_connected = false;
                    changed = true;
                }
                if (bad_frames_only && !last_->fault) {
                    last_->fault = true;
                    fault_ = "camera delivers only unusable frames: " + cam.last_error;
                    spdlog::error("engine: no usable frame for {} ms, results flagged as fault ({})",
                                  std::chrono::duration_cast<std::chrono::milliseconds>(now - last_delivery).count(),
                                  cam.last_error);
                    changed = true;
                }
                if (changed) server_.publish(*last_);
            }
            camera_stats_ = cam;
        }
        if (now >= next_slow) {
            next_slow = now + cfg_.history_period;
            PipelineStatus s = status();
            metrics_.update_camera(cam);
            metrics_.update_engine(s.engine, stalled, slot_.superseded());
            const protocol::CommandState cmd = server_.command_state();
            const double hb_age = cmd.plc_heartbeat_changed == protocol::SteadyTime{}
                                      ? INFINITY
                                      : std::chrono::duration<double>(now - cmd.plc_heartbeat_changed).count();
            metrics_.update_modbus(server_.counters(), hb_age);
            metrics_.set_rates(cam.frame_rate_hz, s.age_ms >= 0 && s.age_ms < 2000 ? s.engine_fps : 0.0);
            if (s.last && !s.valid) {
                metrics_.set_result(false, static_cast<vision::EngineMode>(s.last->mode),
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
    }
}

std::shared_ptr<const SnapshotData> Pipeline::snapshot() const {
    std::lock_guard lock(view_mutex_);
    return snapshot_;
}

bool Pipeline::healthy() const { return engine_alive_ && !stalled_; }

PipelineStatus Pipeline::status() const {
    PipelineStatus s;
    std::vector<double> lat;
    const Clock::time_point now = Clock::now();
    {
        std::lock_guard lock(view_mutex_);
        s.last = last_;
        s.engine_fps = engine_fps_;
        s.frames_processed = frames_processed_;
        s.engine = engine_stats_;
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
    if (s.stalled) s.fault = "engine stalled";
    s.camera_fps = s.camera.frame_rate_hz;
    s.frames_superseded = slot_.superseded();
    if (s.last) {
        s.age_ms = ms_between(s.last->capture_time, now);
        s.valid = result_valid(*s.last, now) && !s.stalled;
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
