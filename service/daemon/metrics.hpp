// The Prometheus metrics of seamtrackd (prometheus-cpp core; served by our own
// HTTP server through the text serializer). Names follow Prometheus
// conventions: base units, _total counters, ratios 0..1. docs/operations.md
// lists them; deploy/grafana-dashboard.json and deploy/alerts.yml use them.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>

#include "protocol/counters.hpp"
#include "service/sources/frame_source.hpp"
#include "vision/measurement.hpp"
#include "vision/tracking_engine.hpp"

namespace prometheus {
class Registry;
class Counter;
class Gauge;
class Histogram;
}  // namespace prometheus

namespace seamtrack::service {

class Metrics {
public:
    explicit Metrics(const std::string& version);
    ~Metrics();
    Metrics(const Metrics&) = delete;
    Metrics& operator=(const Metrics&) = delete;

    // Engine thread, once per processed frame.
    void frame_processed(const vision::StageTimes& stage_ms, double engine_ms, double capture_to_registers_s);
    void set_result(bool valid, vision::EngineMode mode, const std::array<double, 2>& confidence,
                    const std::array<double, 2>& offset_mm);
    // Supervisor thread (one thread: the mirrored counters keep their last value).
    void update_engine(const vision::EngineStats& stats, bool stalled, std::uint64_t superseded_frames);
    void update_camera(const SourceStats& stats);
    void update_modbus(const protocol::CountersSnapshot& c, double plc_heartbeat_age_s);
    void set_rates(double camera_hz, double engine_hz);
    // The spacing self-check (spacing_check.hpp): ratio 0 = window not full yet (NaN).
    void set_spacing_check(bool mismatch, double ratio);
    void set_job(std::uint16_t job);  // the active job's number
    // Snapshots to disk (service/daemon/snapshot_recorder.hpp), before each exposition.
    void update_recording(bool enabled, bool ok, std::uint64_t written, std::uint64_t failed, std::uint64_t skipped);
    // Recordings in the dataset format (service/daemon/sequence_recorder.hpp), likewise.
    void update_sequences(bool enabled, bool ok, bool active, std::uint64_t written, std::uint64_t failed,
                          std::uint64_t refused, std::size_t ring_bytes);
    // Main thread, after each configuration reload (SIGHUP): applied or refused.
    void config_reload(bool applied);
    // HTTP thread.
    void http_request();
    std::string text(double uptime_s);  // the exposition (text format 0.0.4)

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace seamtrack::service
