#include "service/daemon/metrics.hpp"

#include <cmath>
#include <sstream>

#include <prometheus/counter.h>
#include <prometheus/gauge.h>
#include <prometheus/histogram.h>
#include <prometheus/registry.h>
#include <prometheus/text_serializer.h>

namespace seamtrack::service {

// A counter that follows a monotonic count kept elsewhere (source, engine, Modbus
// server). Not in the anonymous namespace: Metrics::Impl (external linkage) holds
// them, which GCC warns about (-Wsubobject-linkage) when this file is part of a
// unity build.
struct MirroredCounter {
    prometheus::Counter* counter = nullptr;
    std::uint64_t last = 0;
    void follow(std::uint64_t now) {
        if (now > last) counter->Increment(static_cast<double>(now - last));
        last = now;  // a count that restarted (new source) is followed from its new value
    }
};

namespace {

using prometheus::BuildCounter;
using prometheus::BuildGauge;
using prometheus::BuildHistogram;

// Around the frame budget: 0.5 ms .. 250 ms.
prometheus::Histogram::BucketBoundaries time_buckets() {
    return {0.0005, 0.001, 0.002, 0.003, 0.005, 0.0075, 0.01, 0.015, 0.02, 0.03, 0.05, 0.1, 0.25};
}

// The one series of an unlabelled metric, and the family of a labelled one.
prometheus::Gauge* gauge(prometheus::Registry& r, const std::string& name, const std::string& help) {
    return &BuildGauge().Name(name).Help(help).Register(r).Add({});
}
prometheus::Counter* counter(prometheus::Registry& r, const std::string& name, const std::string& help) {
    return &BuildCounter().Name(name).Help(help).Register(r).Add({});
}
prometheus::Family<prometheus::Gauge>& gauge_family(prometheus::Registry& r, const std::string& name,
                                                    const std::string& help) {
    return BuildGauge().Name(name).Help(help).Register(r);
}
prometheus::Family<prometheus::Counter>& counter_family(prometheus::Registry& r, const std::string& name,
                                                        const std::string& help) {
    return BuildCounter().Name(name).Help(help).Register(r);
}

}  // namespace

struct Metrics::Impl {
    std::shared_ptr<prometheus::Registry> registry = std::make_shared<prometheus::Registry>();
    prometheus::Gauge* uptime = nullptr;
    prometheus::Counter* frames = nullptr;
    MirroredCounter dropped_superseded, dropped_camera;
    prometheus::Gauge *rate_camera = nullptr, *rate_engine = nullptr;
    prometheus::Histogram* stage_total = nullptr;
    std::array<prometheus::Histogram*, vision::kStageCount> stage{};
    prometheus::Histogram* latency = nullptr;
    std::array<prometheus::Gauge*, 2> confidence{}, offset{};  // index vision::LineId
    prometheus::Gauge* valid = nullptr;
    std::array<prometheus::Gauge*, 3> mode{};
    MirroredCounter redetections, relocks;
    prometheus::Gauge* stalled = nullptr;
    prometheus::Gauge* camera_connected = nullptr;
    MirroredCounter reconnects, err_timeout, err_stream, err_rejected, err_underrun, err_connect, err_missing;
    prometheus::Gauge* modbus_clients = nullptr;
    MirroredCounter modbus_requests, modbus_exceptions, modbus_accepted, modbus_refused;
    prometheus::Gauge* plc_heartbeat_age = nullptr;
    prometheus::Counter* http_requests = nullptr;
    prometheus::Gauge *recording_enabled = nullptr, *recording_ok = nullptr;
    MirroredCounter rec_written, rec_failed, rec_skipped;
    prometheus::Gauge *seq_enabled = nullptr, *seq_ok = nullptr, *seq_active = nullptr, *seq_ring = nullptr;
    MirroredCounter seq_written, seq_failed, seq_refused;
    prometheus::Counter *reload_applied = nullptr, *reload_refused = nullptr;
    prometheus::Gauge* reload_ok = nullptr;
    prometheus::Gauge *spacing_mismatch = nullptr, *spacing_ratio = nullptr;
    prometheus::Gauge* job = nullptr;

    // The metrics by concern, registered in this order (the exposition keeps it).
    void add_engine(prometheus::Registry& r);
    void add_result(prometheus::Registry& r);
    void add_camera(prometheus::Registry& r);
    void add_modbus(prometheus::Registry& r);
    void add_service(prometheus::Registry& r);
};

// Frames processed and dropped, rates, stage times and capture-to-registers latency.
void Metrics::Impl::add_engine(prometheus::Registry& r) {
    frames = counter(r, "seamtrack_frames_processed_total", "Frames the engine processed");
    auto& dropped = counter_family(r, "seamtrack_frames_dropped_total",
                                   "Frames not processed: superseded = a newer frame arrived while the engine was "
                                   "busy; camera = lost, incomplete or rejected before the engine");
    dropped_superseded.counter = &dropped.Add({{"reason", "superseded"}});
    dropped_camera.counter = &dropped.Add({{"reason", "camera"}});
    auto& rate = gauge_family(r, "seamtrack_frame_rate_hz", "Recent frame rate");
    rate_camera = &rate.Add({{"stage", "camera"}});
    rate_engine = &rate.Add({{"stage", "engine"}});
    auto& stages = BuildHistogram()
                       .Name("seamtrack_engine_stage_seconds")
                       .Help("Engine time per frame by stage (total = the whole frame)")
                       .Register(r);
    stage_total = &stages.Add({{"stage", "total"}}, time_buckets());
    for (std::size_t s = 0; s < vision::kStageCount; ++s)
        stage[s] = &stages.Add({{"stage", vision::kStageNames[s]}}, time_buckets());
    latency = &BuildHistogram()
                   .Name("seamtrack_capture_to_registers_seconds")
                   .Help("From frame capture to the result in the Modbus registers")
                   .Register(r)
                   .Add({}, time_buckets());
}

// The newest result: confidence and offset per line, valid, mode; tracker events; stall.
void Metrics::Impl::add_result(prometheus::Registry& r) {
    auto& conf = gauge_family(r, "seamtrack_confidence", "Confidence per line of the newest result (0..1)");
    auto& off = gauge_family(r, "seamtrack_offset_mm",
                             "Lateral offset per line at the torch row, mm (NaN when not valid)");
    confidence[0] = &conf.Add({{"line", "calibration"}});
    confidence[1] = &conf.Add({{"line", "groove"}});
    offset[0] = &off.Add({{"line", "calibration"}});
    offset[1] = &off.Add({{"line", "groove"}});
    valid =
        gauge(r, "seamtrack_result_valid", "1 when the newest result is valid to steer by (as the Modbus valid bit)");
    auto& modes = gauge_family(r, "seamtrack_mode", "Engine mode of the newest result (1 = active)");
    mode[0] = &modes.Add({{"mode", "detecting"}});
    mode[1] = &modes.Add({{"mode", "tracking"}});
    mode[2] = &modes.Add({{"mode", "lost"}});
    redetections.counter = counter(r, "seamtrack_redetections_total", "Full detections run after the first lock");
    relocks.counter = counter(r, "seamtrack_relocks_total", "Tracks replaced by a disagreeing re-detection");
    stalled =
        gauge(r, "seamtrack_engine_stalled", "1 while the engine is stuck on one frame longer than its stall limit");
}

void Metrics::Impl::add_camera(prometheus::Registry& r) {
    camera_connected = gauge(r, "seamtrack_camera_connected", "1 while the camera delivers frames");
    reconnects.counter = counter(r, "seamtrack_camera_reconnects_total", "Camera re-opened after a loss");
    auto& err = counter_family(r, "seamtrack_camera_errors_total", "Camera and stream problems by kind");
    err_timeout.counter = &err.Add({{"kind", "timeout"}});
    err_stream.counter = &err.Add({{"kind", "stream"}});
    err_rejected.counter = &err.Add({{"kind", "rejected"}});
    err_underrun.counter = &err.Add({{"kind", "underrun"}});
    err_connect.counter = &err.Add({{"kind", "connect"}});
    err_missing.counter = &err.Add({{"kind", "missing"}});
}

// The Modbus server's clients, requests and connections, and the PLC's heartbeat.
void Metrics::Impl::add_modbus(prometheus::Registry& r) {
    modbus_clients = gauge(r, "seamtrack_modbus_clients", "Open Modbus TCP connections");
    modbus_requests.counter = counter(r, "seamtrack_modbus_requests_total", "Well-formed Modbus requests");
    modbus_exceptions.counter = counter(r, "seamtrack_modbus_exceptions_total", "Modbus exception replies");
    auto& conns = counter_family(r, "seamtrack_modbus_connections_total", "Modbus TCP connections by result");
    modbus_accepted.counter = &conns.Add({{"result", "accepted"}});
    modbus_refused.counter = &conns.Add({{"result", "refused"}});
    plc_heartbeat_age = gauge(r, "seamtrack_plc_heartbeat_age_seconds",
                              "Seconds since the PLC heartbeat register last changed (+Inf: never)");
}

// HTTP requests, snapshot recording and configuration reloads.
void Metrics::Impl::add_service(prometheus::Registry& r) {
    http_requests = counter(r, "seamtrack_http_requests_total", "HTTP requests served");
    recording_enabled =
        gauge(r, "seamtrack_recording_enabled", "1 when snapshots are recorded to disk (recording.dir set)");
    recording_ok =
        gauge(r, "seamtrack_recording_ok", "0 when the last snapshot write failed (disk full, folder unwritable)");
    auto& rec = counter_family(r, "seamtrack_recording_snapshots_total",
                               "Snapshots to disk by result: written, failed (nothing kept), skipped (writer busy or "
                               "within min_interval)");
    rec_written.counter = &rec.Add({{"result", "written"}});
    rec_failed.counter = &rec.Add({{"result", "failed"}});
    rec_skipped.counter = &rec.Add({{"result", "skipped"}});
    seq_enabled = gauge(r, "seamtrack_sequence_recording_enabled",
                        "1 when recordings in the dataset format are possible (recording.sequences_dir set)");
    seq_ok = gauge(r, "seamtrack_sequence_recording_ok",
                   "0 when the last recording failed (disk full, folder unwritable, writer behind)");
    seq_active = gauge(r, "seamtrack_sequence_recording_active", "1 while a recording is taken or written");
    seq_ring = gauge(r, "seamtrack_sequence_pretrigger_bytes", "Memory held by the pre-trigger ring of frames");
    auto& seq = counter_family(r, "seamtrack_sequence_recordings_total",
                               "Recordings by result: written, failed (nothing kept), refused (one was active, or "
                               "recording off)");
    seq_written.counter = &seq.Add({{"result", "written"}});
    seq_failed.counter = &seq.Add({{"result", "failed"}});
    seq_refused.counter = &seq.Add({{"result", "refused"}});
    auto& reload = counter_family(r, "seamtrack_config_reloads_total",
                                  "Configuration reloads (SIGHUP) by result: applied, or refused (invalid: the "
                                  "running configuration stays)");
    reload_applied = &reload.Add({{"result", "applied"}});
    reload_refused = &reload.Add({{"result", "refused"}});
    reload_ok = gauge(r, "seamtrack_config_last_reload_ok", "0 when the last configuration reload was refused, else 1");
    spacing_mismatch = gauge(r, "seamtrack_spacing_mismatch",
                             "1 while the median measured line spacing of the last tracked frames differs from the "
                             "spacing prior by more than engine.spacing_warning_share (calibration warning), else 0");
    spacing_ratio = gauge(r, "seamtrack_spacing_ratio",
                          "Median measured line spacing over the spacing prior (NaN until the window is full)");
    job = gauge(r, "seamtrack_job", "The active job's number (register 27; 0 = the default job)");
}

Metrics::Metrics(const std::string& version) : impl_(std::make_unique<Impl>()) {
    auto& r = *impl_->registry;
    auto& I = *impl_;
    BuildGauge()
        .Name("seamtrack_build_info")
        .Help("Build information; always 1")
        .Register(r)
        .Add({{"version", version}})
        .Set(1);
    I.uptime = gauge(r, "seamtrack_uptime_seconds", "Seconds since the service started");
    I.add_engine(r);
    I.add_result(r);
    I.add_camera(r);
    I.add_modbus(r);
    I.add_service(r);
    I.recording_ok->Set(1);
    I.seq_ok->Set(1);
    I.reload_ok->Set(1);
    I.spacing_ratio->Set(NAN);
    I.offset[0]->Set(NAN);
    I.offset[1]->Set(NAN);
    I.plc_heartbeat_age->Set(INFINITY);
}

Metrics::~Metrics() = default;

void Metrics::frame_processed(const vision::StageTimes& stage_ms, double engine_ms, double capture_to_registers_s) {
    impl_->frames->Increment();
    impl_->stage_total->Observe(engine_ms / 1000.0);
    for (std::size_t s = 0; s < vision::kStageCount; ++s)
        if (stage_ms[s] > 0) impl_->stage[s]->Observe(stage_ms[s] / 1000.0);
    impl_->latency->Observe(capture_to_registers_s);
}

void Metrics::set_result(bool valid, vision::EngineMode mode, const std::array<double, 2>& confidence,
                         const std::array<double, 2>& offset_mm) {
    impl_->valid->Set(valid ? 1 : 0);
    for (std::size_t m = 0; m < 3; ++m) impl_->mode[m]->Set(static_cast<std::size_t>(mode) == m ? 1 : 0);
    for (int line = 0; line < 2; ++line) {
        impl_->confidence[line]->Set(confidence[line]);
        impl_->offset[line]->Set(valid ? offset_mm[line] : NAN);
    }
}

void Metrics::update_engine(const vision::EngineStats& s, bool stalled, std::uint64_t superseded) {
    impl_->redetections.follow(s.redetections);
    impl_->relocks.follow(s.relocks);
    impl_->stalled->Set(stalled ? 1 : 0);
    impl_->dropped_superseded.follow(superseded);
}

void Metrics::update_camera(const SourceStats& s) {
    auto& I = *impl_;
    I.camera_connected->Set(s.connected ? 1 : 0);
    I.reconnects.follow(s.reconnects);
    I.err_timeout.follow(s.timeouts);
    I.err_stream.follow(s.stream_errors);
    I.err_rejected.follow(s.rejected_frames);
    I.err_underrun.follow(s.underruns);
    I.err_connect.follow(s.connect_failures);
    I.err_missing.follow(s.missing_frames);
    I.dropped_camera.follow(s.missing_frames + s.rejected_frames + s.stream_errors);
}

void Metrics::update_modbus(const protocol::CountersSnapshot& c, double plc_heartbeat_age_s) {
    auto& I = *impl_;
    I.modbus_clients->Set(static_cast<double>(c.connections_open));
    I.modbus_requests.follow(c.requests_total);
    I.modbus_exceptions.follow(c.exceptions_total);
    I.modbus_accepted.follow(c.connections_accepted);
    I.modbus_refused.follow(c.connections_refused);
    I.plc_heartbeat_age->Set(plc_heartbeat_age_s);
}

void Metrics::set_rates(double camera_hz, double engine_hz) {
    impl_->rate_camera->Set(camera_hz);
    impl_->rate_engine->Set(engine_hz);
}

void Metrics::set_spacing_check(bool mismatch, double ratio) {
    impl_->spacing_mismatch->Set(mismatch ? 1 : 0);
    impl_->spacing_ratio->Set(ratio > 0 ? ratio : NAN);
}

void Metrics::set_job(std::uint16_t job) { impl_->job->Set(job); }

void Metrics::update_recording(bool enabled, bool ok, std::uint64_t written, std::uint64_t failed,
                               std::uint64_t skipped) {
    auto& I = *impl_;
    I.recording_enabled->Set(enabled ? 1 : 0);
    I.recording_ok->Set(ok ? 1 : 0);
    I.rec_written.follow(written);
    I.rec_failed.follow(failed);
    I.rec_skipped.follow(skipped);
}

void Metrics::update_sequences(bool enabled, bool ok, bool active, std::uint64_t written, std::uint64_t failed,
                               std::uint64_t refused, std::size_t ring_bytes) {
    auto& I = *impl_;
    I.seq_enabled->Set(enabled ? 1 : 0);
    I.seq_ok->Set(ok ? 1 : 0);
    I.seq_active->Set(active ? 1 : 0);
    I.seq_ring->Set(static_cast<double>(ring_bytes));
    I.seq_written.follow(written);
    I.seq_failed.follow(failed);
    I.seq_refused.follow(refused);
}

void Metrics::config_reload(bool applied) {
    (applied ? impl_->reload_applied : impl_->reload_refused)->Increment();
    impl_->reload_ok->Set(applied ? 1 : 0);
}

void Metrics::http_request() { impl_->http_requests->Increment(); }

std::string Metrics::text(double uptime_s) {
    impl_->uptime->Set(uptime_s);
    std::ostringstream os;
    prometheus::TextSerializer().Serialize(os, impl_->registry->Collect());
    return os.str();
}

}  // namespace seamtrack::service
