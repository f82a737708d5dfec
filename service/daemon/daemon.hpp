// seamtrackd assembled from its configuration: the frame source, the Modbus
// server, the pipeline, the metrics and the HTTP server with its routes.
// main() only parses the command line, sets up logging and waits for a signal.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>

#include "service/config/service_config.hpp"
#include "service/daemon/pipeline.hpp"
#include "service/sources/simulated_camera.hpp"

namespace seamtrack::service {

namespace http {
class HttpServer;
}
class Metrics;

// The source named by cfg.camera (sim, GigE, files). Throws ConfigError/runtime_error.
std::unique_ptr<FrameSource> make_frame_source(const ServiceConfig& cfg);
// The simulated camera's settings (scene from `simulation` and `geometry`).
SimulatedCameraConfig make_simulated_camera_config(const ServiceConfig& cfg);
// A file source that is a dataset folder brings its geometry, spacing and torch
// row (meta.json); they replace the configured ones. Throws on a bad meta.json.
void adopt_dataset_geometry(ServiceConfig& cfg);
// The engine's settings from the configuration.
PipelineConfig make_pipeline_config(const ServiceConfig& cfg);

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

    std::uint16_t modbus_port() const;
    std::uint16_t http_port() const;
    bool healthy() const;
    Pipeline& pipeline() { return *pipeline_; }
    const ServiceConfig& config() const { return cfg_; }

private:
    ServiceConfig cfg_;
    std::string version_;
    std::chrono::steady_clock::time_point started_;
    std::unique_ptr<FrameSource> source_;
    std::unique_ptr<protocol::Server> modbus_;
    std::unique_ptr<Metrics> metrics_;
    std::unique_ptr<Pipeline> pipeline_;
    std::unique_ptr<http::HttpServer> http_;
    bool running_ = false;
    // The last encoded snapshot of a valid result, reused while no newer frame was processed.
    std::mutex jpeg_mutex_;
    std::uint64_t jpeg_sequence_ = 0;
    std::string jpeg_;
};

}  // namespace seamtrack::service
