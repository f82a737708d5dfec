// seamtrackd assembled from its configuration: the frame source, the Modbus
// server, the pipeline, the metrics and the HTTP server with its routes.
// main() only parses the command line, sets up logging and waits for a signal.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "service/config/service_config.hpp"
#include "service/daemon/pipeline.hpp"
#include "service/sources/simulated_camera.hpp"

namespace seamtrack::service {

namespace http {
class HttpServer;
}
class Metrics;
class SnapshotRecorder;
class SequenceRecorder;
class WritePolicy;
class HttpRoutes;
struct ReloadState;

// What a configuration reload (SIGHUP) did.
struct ReloadOutcome {
    bool applied = false;                 // false: refused, the running configuration stays
    std::string error;                    // why it was refused (names the file and key)
    std::vector<std::string> applied_keys;  // changed and now in effect
    std::vector<std::string> restart_keys;  // changed, but only a restart applies them
};

// The source named by cfg.camera (sim, GigE, files). Throws ConfigError/runtime_error.
std::unique_ptr<FrameSource> make_frame_source(const ServiceConfig& cfg);
// The simulated camera's settings (scene from `simulation` and `geometry`).
SimulatedCameraConfig make_simulated_camera_config(const ServiceConfig& cfg);
// A file source that is a dataset folder brings its geometry, spacing and torch
// row (meta.json); they replace the configured ones. Throws on a bad meta.json.
void adopt_dataset_geometry(ServiceConfig& cfg);
// The engine's settings from the configuration (the jobs included).
PipelineConfig make_pipeline_config(const ServiceConfig& cfg);
// The Modbus server's settings (register 70 accepts the configured jobs).
protocol::ServerConfig make_modbus_server_config(const ServiceConfig& cfg);

class Daemon {
public:
    Daemon(ServiceConfig cfg, std::string version);
    ~Daemon();
    Daemon(const Daemon&) = delete;
    Daemon& operator=(const Daemon&) = delete;

    // Binds Modbus and HTTP, starts the pipeline and the source. Throws
    // (std::system_error for a port in use, std::runtime_error for a source
    // that cannot exist) with a message naming what failed.
    void start();
    void stop();  // source stopped, sockets closed; idempotent

    // Re-reads the configuration through `load` (throws ConfigError when invalid).
    // An invalid one is refused and changes nothing; a valid one applies the keys
    // that can change while running (log_level, http.snapshot_quality,
    // recording.*) and names the others, which wait for a restart.
    ReloadOutcome reload(const std::function<ServiceConfig()>& load);

    std::uint16_t modbus_port() const;
    std::uint16_t http_port() const;
    bool healthy() const;
    Pipeline& pipeline() { return *pipeline_; }
    const ServiceConfig& config() const { return cfg_; }

private:
    ReloadState reload_state() const;  // for the HTTP routes, under reload_mutex_

    ServiceConfig cfg_;
    std::string version_;
    std::shared_ptr<const Clock> clock_ = steady_clock();  // every part of the daemon reads this one
    SteadyTime started_;
    std::unique_ptr<FrameSource> source_;
    std::unique_ptr<protocol::Server> modbus_;
    std::unique_ptr<Metrics> metrics_;
    std::unique_ptr<Pipeline> pipeline_;
    std::unique_ptr<HttpRoutes> routes_;  // outlives http_, which calls it
    std::unique_ptr<http::HttpServer> http_;
    std::unique_ptr<SnapshotRecorder> recorder_;
    std::unique_ptr<SequenceRecorder> sequences_;
    std::unique_ptr<WritePolicy> write_policy_;
    bool running_ = false;
    // The configuration now in effect for reloadable keys, and the last reload (guarded by reload_mutex_).
    mutable std::mutex reload_mutex_;
    ServiceConfig applied_cfg_;
    std::uint64_t reloads_applied_ = 0, reloads_refused_ = 0;
    std::string reload_error_;               // of the last reload; "" = it was applied (or none yet)
    std::vector<std::string> restart_keys_;  // changed in the file since start, waiting for a restart
};

}  // namespace seamtrack::service
