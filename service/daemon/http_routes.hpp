// seamtrackd's HTTP endpoints, one function each: /metrics, /status,
// /snapshot.jpg, /healthz, the live page (/), and the recordings (POST
// /record, the service's only write endpoint; GET /recordings[/NAME.tar]). handle() is the handler the
// HttpServer calls on its I/O thread; everything it reads is thread-safe.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <mutex>
#include <string>
#include <vector>

#include "clock/steady_clock.hpp"
#include "service/http/http_server.hpp"

namespace protocol {
class Server;
}

namespace seamtrack::service {

class Metrics;
class Pipeline;
class SnapshotRecorder;
class SequenceRecorder;
class WritePolicy;

// The configuration side of /status and /snapshot.jpg, read from the daemon
// under its reload lock.
struct ReloadState {
    std::string config_file;
    std::uint64_t reloads_applied = 0, reloads_refused = 0;
    std::string last_reload_error;             // "" = the last reload was applied (or none yet)
    std::vector<std::string> restart_required;  // changed in the file since start
    int snapshot_quality = 80;                 // in effect now (reloadable)
};

// What the endpoints read; every reference outlives the HttpRoutes.
struct RouteSources {
    std::string version;
    SteadyTime started;
    std::string camera_kind;  // "sim", "gige", "file"
    Metrics& metrics;
    SnapshotRecorder& recorder;
    SequenceRecorder& sequences;
    WritePolicy& write_policy;
    Pipeline& pipeline;
    protocol::Server& modbus;
    std::function<ReloadState()> reload_state;  // thread-safe
    std::shared_ptr<const Clock> clock = steady_clock();  // uptime, ages
};

class HttpRoutes {
public:
    explicit HttpRoutes(RouteSources sources);

    // Counts the request and answers it from the endpoint its path names (404 otherwise).
    http::Response handle(const http::Request& request);

    http::Response metrics();
    http::Response status();
    http::Response snapshot();
    http::Response healthz() const;
    // POST /record?seconds=N (the write policy first: 403 / 429), GET /recordings (JSON),
    // GET /recordings/NAME.tar (the folder as one tar archive).
    http::Response record(const http::Request& request);
    http::Response recordings() const;
    http::Response recording_archive(const std::string& name) const;
    static http::Response live_page();
    static http::Response not_found();

private:
    double uptime_s() const;

    RouteSources src_;
    // The last encoded snapshot of a valid result, reused while no newer frame was processed.
    std::mutex jpeg_mutex_;
    std::uint64_t jpeg_sequence_ = 0;
    std::string jpeg_;
};

}  // namespace seamtrack::service
