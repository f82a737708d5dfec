#include "service/daemon/daemon.hpp"

#include <filesystem>
#include <map>

#include <spdlog/spdlog.h>

#include "dataset/dataset.hpp"
#include "service/config/config_keys.hpp"
#include "service/daemon/http_routes.hpp"
#include "dataset/recording.hpp"
#include "service/daemon/metrics.hpp"
#include "service/daemon/sequence_recorder.hpp"
#include "service/daemon/snapshot_recorder.hpp"
#include "service/daemon/write_policy.hpp"
#include "service/http/http_server.hpp"
#include "service/sources/file_source.hpp"
#include "service/sources/gige_camera_source.hpp"
#include "service/sources/simulated_camera.hpp"

namespace seamtrack::service {

namespace {

// ROI width/height 0 in the configuration: the geometry's frame size (the
// engine is calibrated for exactly that image), at the configured offset.
GigECameraConfig gige_config(const CameraConfig& c, const vision::CameraGeometry& geometry) {
    GigECameraConfig g;
    g.address = c.address;
    g.pixel_format = c.pixel_format;
    g.exposure_us = c.exposure_us;
    g.gain = c.gain;
    g.frame_rate_hz = c.frame_rate_hz;
    g.roi_x = c.roi_x;
    g.roi_y = c.roi_y;
    g.roi_width = c.roi_width > 0 ? c.roi_width : geometry.width;
    g.roi_height = c.roi_height > 0 ? c.roi_height : geometry.height;
    g.packet_size = c.packet_size;
    g.buffers = c.buffers;
    g.frame_timeout = c.frame_timeout;
    g.reconnect_initial = c.reconnect_initial;
    g.reconnect_max = c.reconnect_max;
    return g;
}

const char* kind_name(CameraKind k) {
    switch (k) {
        case CameraKind::kGigE: return "gige";
        case CameraKind::kFiles: return "file";
        default: return "sim";
    }
}

// One setting of the reload diff: "section.key" with its value as to_yaml()
// writes it. A sub-map (camera.roi) is one setting, as it is one line of YAML.
struct Setting {
    std::string value;
    bool reloadable = true;  // every key of it is reloadable (config_keys.cpp)
};

std::map<std::string, Setting> flat_settings(const ServiceConfig& cfg) {
    std::map<std::string, Setting> out;
    for (const ConfigKey& key : config_keys()) {
        const std::string path(key.path);
        const auto first = path.find('.');
        const auto second = first == std::string::npos ? std::string::npos : path.find('.', first + 1);
        Setting& s = out[path.substr(0, second)];
        s.value += (s.value.empty() ? "" : ", ") + value_text(key, cfg);
        s.reloadable = s.reloadable && key.reloadable;
    }
    out["jobs"] = Setting{jobs_text(cfg), false};  // the list of records: a restart applies it
    return out;
}

}  // namespace

std::unique_ptr<FrameSource> make_frame_source(const ServiceConfig& cfg) {
    switch (cfg.camera.kind) {
        case CameraKind::kGigE: return std::make_unique<GigECameraSource>(gige_config(cfg.camera, cfg.geometry));
        case CameraKind::kFiles: {
            FileSourceConfig f;
            f.path = cfg.camera.path;
            f.frame_rate_hz = cfg.camera.frame_rate_hz > 0 ? cfg.camera.frame_rate_hz : 10.0;
            f.loop = cfg.camera.loop;
            return std::make_unique<FileSource>(f);
        }
        case CameraKind::kSimulated: break;
    }
    return std::make_unique<SimulatedCameraSource>(make_simulated_camera_config(cfg));
}

SimulatedCameraConfig make_simulated_camera_config(const ServiceConfig& cfg) {
    const SimulationConfig& s = cfg.simulation;
    SimulatedCameraConfig sim;
    sim.scene.camera = cfg.geometry;
    sim.scene.line_spacing_mm = s.line_spacing_mm;
    sim.scene.calibration_x_mm = s.calibration_x_mm;
    sim.scene.heading_deg = s.heading_deg;
    sim.scene.groove = s.groove;
    sim.scene.rust = s.rust;
    sim.scene.scratches = s.scratches;
    sim.scene.glare = s.glare;
    sim.scene.flame = s.flame;
    sim.scene.noise_sigma = s.noise_sigma;
    sim.scene.travel_mm_per_frame = cfg.engine.travel_mm_per_frame;
    sim.seed = s.seed;
    sim.frame_rate_hz = cfg.camera.frame_rate_hz > 0 ? cfg.camera.frame_rate_hz : s.frame_rate_hz;
    sim.ring_frames = s.ring_frames;
    sim.wobble_mm = s.wobble_mm;
    sim.interface_address = s.interface_address;
    sim.serial = s.serial;
    sim.camera = gige_config(cfg.camera, cfg.geometry);
    sim.camera.address = s.interface_address;
    sim.camera.frame_rate_hz = sim.frame_rate_hz;
    return sim;
}

PipelineConfig make_pipeline_config(const ServiceConfig& cfg) {
    PipelineConfig p;
    p.detector.camera = cfg.geometry;
    p.detector.line_spacing_mm = cfg.engine.expected_spacing_mm;
    p.detector.spacing_sigma_rel = cfg.engine.spacing_sigma_rel;
    p.detector.max_line_width_mm = cfg.engine.max_line_width_mm;
    p.detector.max_bevel_width_mm = cfg.engine.max_bevel_width_mm;
    p.detector.torch_row = cfg.engine.torch_row;
    p.detector.seed = cfg.engine.seed;
    p.tracking.travel_mm_per_frame = cfg.engine.travel_mm_per_frame;
    p.stall_limit = cfg.engine.stall_limit;
    p.min_confidence = cfg.engine.min_confidence;
    for (std::size_t n = 0; n < job_count(cfg); ++n) {
        const JobConfig j = job_at(cfg, n);
        PipelineJob pj;
        pj.name = j.name;
        pj.expected_spacing_mm = j.expected_spacing_mm;
        pj.spacing_sigma_rel = j.spacing_sigma_rel;
        pj.torch_row = j.torch_row;
        pj.min_confidence = j.min_confidence;
        pj.engraved_only = j.groove == JobGroove::kEngraved;
        pj.mirrored = j.line_order == LineOrder::kGrooveLeft;
        p.jobs.push_back(pj);
    }
    p.spacing_check.share = cfg.engine.spacing_warning_share;
    p.spacing_check.frames = static_cast<std::size_t>(cfg.engine.spacing_warning_frames);
    p.stale_limit = cfg.modbus.stale_limit;
    return p;
}

Daemon::Daemon(ServiceConfig cfg, std::string version) : cfg_(std::move(cfg)), version_(std::move(version)) {}

Daemon::~Daemon() { stop(); }

void adopt_dataset_geometry(ServiceConfig& cfg) {
    if (cfg.camera.kind != CameraKind::kFiles) return;
    const std::filesystem::path meta = std::filesystem::path(cfg.camera.path) / "meta.json";
    std::error_code ec;
    if (!std::filesystem::is_regular_file(meta, ec)) return;
    // A dataset folder says how it was taken: its camera, frame size, spacing and torch row win.
    const eval::DatasetMeta m = eval::load_meta(cfg.camera.path);  // throws DatasetError naming the file
    cfg.geometry = m.camera;
    if (m.line_spacing_mm > 0) cfg.engine.expected_spacing_mm = m.line_spacing_mm;
    cfg.engine.torch_row = m.ref_row;
    if (m.travel_mm_per_frame > 0) cfg.engine.travel_mm_per_frame = m.travel_mm_per_frame;
    // A recording also says how its engine was set up (meta.json recording.engine): the replay
    // builds the same engine, or it could not reproduce the results.
    eval::RecordedEngine rec;
    if (eval::load_recorded_engine(cfg.camera.path, m, rec)) {
        cfg.engine.expected_spacing_mm = rec.detector.line_spacing_mm;
        cfg.engine.spacing_sigma_rel = rec.detector.spacing_sigma_rel;
        cfg.engine.max_line_width_mm = rec.detector.max_line_width_mm;
        cfg.engine.max_bevel_width_mm = rec.detector.max_bevel_width_mm;
        cfg.engine.torch_row = rec.detector.torch_row;
        cfg.engine.seed = rec.detector.seed;
        cfg.engine.travel_mm_per_frame = rec.tracking.travel_mm_per_frame;
        spdlog::info("recording {}: engine settings from meta.json (seed {}, spacing {} mm)", m.name,
                     cfg.engine.seed, cfg.engine.expected_spacing_mm);
    }
    spdlog::info("dataset {}: geometry {}x{} f={} px, pitch {} deg, spacing {} mm, torch row {} (from meta.json)",
                 m.name, m.width, m.height, m.camera.focal_px, m.camera.pitch_deg, cfg.engine.expected_spacing_mm,
                 m.ref_row);
}

protocol::ServerConfig make_modbus_server_config(const ServiceConfig& cfg) {
    protocol::ServerConfig mc;
    mc.bind_address = bind_host(cfg.modbus.listen);
    mc.port = cfg.modbus.listen.port;
    mc.stale_limit = cfg.modbus.stale_limit;
    mc.max_connections = cfg.modbus.max_connections;
    mc.float_word_order =
        cfg.modbus.float_word_order == "cdab" ? protocol::WordOrder::kCdab : protocol::WordOrder::kAbcd;
    mc.allowed_clients = cfg.modbus.allowed_clients;
    mc.command_limits.job_count = static_cast<std::uint16_t>(job_count(cfg));  // register 70 accepts 0..count-1
    return mc;
}

http::ServerConfig make_http_server_config(const ServiceConfig& cfg) {
    http::ServerConfig hc;
    hc.host = bind_host(cfg.http.listen);
    hc.port = cfg.http.listen.port;
    hc.max_connections = cfg.http.max_connections;
    hc.request_timeout = cfg.http.request_timeout;
    hc.max_request_bytes = cfg.http.max_request_bytes;
    return hc;
}

void Daemon::start() {
    if (running_) return;
    started_ = clock_->now();
    adopt_dataset_geometry(cfg_);
    {
        std::lock_guard lk(reload_mutex_);
        applied_cfg_ = cfg_;
    }
    source_ = make_frame_source(cfg_);
    recorder_ = std::make_unique<SnapshotRecorder>(cfg_.recording, cfg_.http.snapshot_quality, clock_);
    if (!cfg_.recording.dir.empty()) spdlog::info("recording snapshots to {}", cfg_.recording.dir);

    modbus_ = std::make_unique<protocol::Server>(make_modbus_server_config(cfg_));
    metrics_ = std::make_unique<Metrics>(version_);
    pipeline_ = std::make_unique<Pipeline>(make_pipeline_config(cfg_), *source_, *modbus_, *metrics_, clock_);
    Pipeline* pipeline = pipeline_.get();
    modbus_->set_command_callback([pipeline](const protocol::Command& c) { pipeline->on_command(c); });
    SnapshotRecorder* recorder = recorder_.get();
    const Clock* clock = clock_.get();
    const PipelineConfig pcfg = make_pipeline_config(cfg_);
    RecordingContext rctx;
    rctx.camera = cfg_.geometry;
    rctx.detector = pcfg.detector;
    rctx.tracking = pcfg.tracking;
    rctx.min_confidence = pcfg.min_confidence;
    rctx.fps = cfg_.camera.frame_rate_hz > 0 ? cfg_.camera.frame_rate_hz
               : cfg_.camera.kind == CameraKind::kSimulated ? cfg_.simulation.frame_rate_hz
                                                             : 0.0;
    rctx.config = config_values(cfg_);
    sequences_ = std::make_unique<SequenceRecorder>(cfg_.recording, rctx, clock_);
    if (!cfg_.recording.sequences_dir.empty()) spdlog::info("recordings go to {}", cfg_.recording.sequences_dir);
    write_policy_ = std::make_unique<WritePolicy>(
        WritePolicyConfig{cfg_.http.allow_write, cfg_.http.write_allowed_clients, cfg_.http.write_min_interval});
    SequenceRecorder* sequences = sequences_.get();
    pipeline_->set_engine_state_wanted([sequences] { return sequences->wants_engine_state(); });
    pipeline_->set_result_observer(
        [recorder, sequences, clock](const std::shared_ptr<const SnapshotData>& snap, bool valid) {
            recorder->observe(snap, valid, clock->now());
            sequences->observe(snap, valid);
        });

    routes_ = std::make_unique<HttpRoutes>(RouteSources{version_, started_, kind_name(cfg_.camera.kind), *metrics_,
                                                        *recorder_, *sequences_, *write_policy_, *pipeline_, *modbus_, [this] { return reload_state(); },
                                                        clock_});
    HttpRoutes* routes = routes_.get();
    http_ = std::make_unique<http::HttpServer>(make_http_server_config(cfg_),
                                               [routes](const http::Request& r) { return routes->handle(r); });

    modbus_->start();  // throws std::system_error naming the address
    try {
        http_->start();
        recorder_->start();
        sequences_->start();
        pipeline_->start();
    } catch (...) {
        sequences_->stop();
        recorder_->stop();
        http_->stop();
        modbus_->stop();
        throw;
    }
    running_ = true;
}

ReloadState Daemon::reload_state() const {
    std::lock_guard lk(reload_mutex_);
    return ReloadState{cfg_.config_file, reloads_applied_, reloads_refused_, reload_error_, restart_keys_,
                       applied_cfg_.http.snapshot_quality};
}

void Daemon::stop() {
    if (!running_) return;
    pipeline_->stop();  // source first, then the engine
    recorder_->stop();
    sequences_->stop();
    http_->stop();
    modbus_->stop();
    running_ = false;
}

ReloadOutcome Daemon::reload(const std::function<ServiceConfig()>& load) {
    ReloadOutcome out;
    ServiceConfig next;
    try {
        next = load();  // parsed and validated, the command-line flags applied again
        adopt_dataset_geometry(next);
    } catch (const std::exception& e) {
        out.error = e.what();
        std::lock_guard lk(reload_mutex_);
        ++reloads_refused_;
        reload_error_ = out.error;
        if (metrics_) metrics_->config_reload(false);
        spdlog::error("configuration reload refused, the running configuration stays: {}", out.error);
        return out;
    }
    std::lock_guard lk(reload_mutex_);
    const auto before = flat_settings(applied_cfg_);
    const auto started_with = flat_settings(cfg_);
    const auto after = flat_settings(next);
    for (const auto& [key, setting] : after) {
        const auto b = before.find(key);
        if (b != before.end() && b->second.value == setting.value) continue;
        if (setting.reloadable) out.applied_keys.push_back(key);
    }
    restart_keys_.clear();
    for (const auto& [key, setting] : after) {
        const auto s0 = started_with.find(key);
        if (!setting.reloadable && (s0 == started_with.end() || s0->second.value != setting.value)) {
            restart_keys_.push_back(key);
        }
    }
    out.restart_keys = restart_keys_;
    applied_cfg_.log_level = next.log_level;
    applied_cfg_.http.snapshot_quality = next.http.snapshot_quality;
    applied_cfg_.recording = next.recording;
    spdlog::set_level(spdlog::level::from_str(next.log_level));
    if (recorder_) recorder_->reconfigure(next.recording, next.http.snapshot_quality);
    if (sequences_) sequences_->reconfigure(next.recording);
    ++reloads_applied_;
    reload_error_.clear();
    if (metrics_) metrics_->config_reload(true);
    out.applied = true;
    std::string applied, restart;
    for (const auto& k : out.applied_keys) applied += (applied.empty() ? "" : ", ") + k;
    for (const auto& k : out.restart_keys) restart += (restart.empty() ? "" : ", ") + k;
    spdlog::info("configuration reloaded: {}{}", applied.empty() ? "nothing to change now" : "applied " + applied,
                 restart.empty() ? "" : "; needs a restart to take effect: " + restart);
    return out;
}

std::uint16_t Daemon::modbus_port() const { return modbus_ ? modbus_->port() : 0; }
std::uint16_t Daemon::http_port() const { return http_ ? http_->port() : 0; }
bool Daemon::healthy() const { return pipeline_ && pipeline_->healthy(); }

}  // namespace seamtrack::service
