// Range and consistency checks of a ServiceConfig: the first bad key is
// reported as "FILE: key.path: what is wrong (got VALUE)".
#include <algorithm>
#include <array>
#include <cmath>
#include <string>

#include "service/config/config_detail.hpp"
#include "service/config/service_config.hpp"

namespace seamtrack::service {

namespace config_detail {
namespace {

class Checker {
public:
    Checker(const ServiceConfig& cfg, const FlagOrigins& flags) : cfg_(cfg), flags_(flags) {}

    [[noreturn]] void fail(const std::string& key, const std::string& what, const std::string& got) const {
        std::string msg;
        if (const auto it = flags_.find(key); it != flags_.end()) {
            msg = "command line: " + it->second + " (" + key + "): ";
        } else {
            if (!cfg_.config_file.empty()) msg = cfg_.config_file + ": ";
            msg += key + ": ";
        }
        msg += what;
        if (!got.empty()) msg += " (got " + got + ")";
        throw ConfigError(msg);
    }
    void require(bool ok, const std::string& key, const std::string& what, double got) const {
        if (!ok) fail(key, what, format_number(got));
    }
    void require(bool ok, const std::string& key, const std::string& what, const std::string& got) const {
        if (!ok) fail(key, what, quoted(got));
    }
    void range(double v, double lo, double hi, const std::string& key) const {
        require(std::isfinite(v) && v >= lo && v <= hi, key, "must be " + format_number(lo) + ".." + format_number(hi), v);
    }
    void unit_interval(double v, const std::string& key) const {
        require(std::isfinite(v) && v >= 0 && v <= 1, key, "must be in [0, 1]", v);
    }
    void positive(double v, const std::string& key) const {
        require(std::isfinite(v) && v > 0, key, "must be > 0", v);
    }
    void ms_range(std::chrono::milliseconds v, long long lo, long long hi, const std::string& key) const {
        if (v.count() < lo || v.count() > hi) {
            fail(key, "must be " + std::to_string(lo) + ".." + std::to_string(hi) + " ms", std::to_string(v.count()));
        }
    }
    void count_range(std::size_t v, std::size_t lo, std::size_t hi, const std::string& key) const {
        if (v < lo || v > hi) fail(key, "must be " + std::to_string(lo) + ".." + std::to_string(hi), std::to_string(v));
    }
    void int_range(long long v, long long lo, long long hi, const std::string& key) const {
        if (v < lo || v > hi) fail(key, "must be " + std::to_string(lo) + ".." + std::to_string(hi), std::to_string(v));
    }

private:
    const ServiceConfig& cfg_;
    const FlagOrigins& flags_;
};

bool same_socket(const ListenAddress& a, const ListenAddress& b) {
    if (a.port == 0 || b.port == 0 || a.port != b.port) return false;
    const auto norm = [](const std::string& h) { return h == "localhost" ? std::string("127.0.0.1") : h; };
    const std::string ha = norm(a.host), hb = norm(b.host);
    return ha == hb || ha == "0.0.0.0" || hb == "0.0.0.0";
}

bool genicam_name(const std::string& s) {
    return !s.empty() && std::all_of(s.begin(), s.end(), [](char c) {
        return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_';
    });
}

}  // namespace

void validate_with_origins(const ServiceConfig& cfg, const FlagOrigins& flags) {
    const Checker k(cfg, flags);

    // camera
    const CameraConfig& c = cfg.camera;
    k.require(!c.source.empty(), "camera.source", "must be sim, file:PATH, an IPv4 address or a device id", c.source);
    switch (c.kind) {
        case CameraKind::kSimulated:
            k.require(c.source == "sim", "camera.source", "kind is simulated but the source is not \"sim\"", c.source);
            break;
        case CameraKind::kFiles:
            k.require(!c.path.empty(), "camera.source", "file: needs a path (file:/data/run1)", c.source);
            break;
        case CameraKind::kGigE:
            k.require(!c.address.empty(), "camera.source", "a GigE camera needs an IPv4 address or a device id",
                      c.source);
            k.require(!looks_dotted_numeric(c.address) || is_ipv4_literal(c.address), "camera.source",
                      "not a valid IPv4 address", c.address);
            k.require(std::none_of(c.address.begin(), c.address.end(),
                                   [](char ch) { return static_cast<unsigned char>(ch) <= ' '; }),
                      "camera.source", "a device id has no spaces or control characters", c.address);
            break;
    }
    k.require(genicam_name(c.pixel_format), "camera.pixel_format",
              "must be a GenICam PixelFormat name such as Mono8", c.pixel_format);
    k.require(c.exposure_us == -1 || (std::isfinite(c.exposure_us) && c.exposure_us > 0 && c.exposure_us <= 1e7),
              "camera.exposure_us", "must be in (0, 10000000] or -1 (leave the camera's value)", c.exposure_us);
    k.require(c.gain == -1 || (std::isfinite(c.gain) && c.gain >= 0 && c.gain <= 1000), "camera.gain",
              "must be in [0, 1000] or -1 (leave the camera's value)", c.gain);
    k.require(c.frame_rate_hz == -1 || (std::isfinite(c.frame_rate_hz) && c.frame_rate_hz > 0 && c.frame_rate_hz <= 1000),
              "camera.frame_rate_hz", "must be in (0, 1000] or -1 (leave the camera's value)", c.frame_rate_hz);
    k.int_range(c.roi_x, 0, 8191, "camera.roi.x");
    k.int_range(c.roi_y, 0, 8191, "camera.roi.y");
    k.int_range(c.roi_width, 0, 8192, "camera.roi.width");
    k.int_range(c.roi_height, 0, 8192, "camera.roi.height");
    if ((c.roi_width == 0) != (c.roi_height == 0)) {
        k.fail(c.roi_width == 0 ? "camera.roi.width" : "camera.roi.height",
               "roi.width and roi.height are both 0 (the geometry's size) or both > 0", std::to_string(0));
    }
    if (c.roi_width == 0 && (c.roi_x != 0 || c.roi_y != 0)) {
        k.fail(c.roi_x != 0 ? "camera.roi.x" : "camera.roi.y", "must be 0 when the ROI is the geometry's size (width 0)",
               std::to_string(c.roi_x != 0 ? c.roi_x : c.roi_y));
    }
    if (c.roi_width > 0) {
        // The ROI is in sensor pixels (the sensor size is only known once connected:
        // the source checks x + width against it). The frames it yields are what the
        // engine sees, so they must have the size geometry describes.
        k.int_range(c.roi_x + c.roi_width, 1, 8192, "camera.roi.x");
        k.int_range(c.roi_y + c.roi_height, 1, 8192, "camera.roi.y");
        if (c.roi_width != cfg.geometry.width) {
            k.fail("camera.roi.width", "must equal geometry.width = " + std::to_string(cfg.geometry.width) +
                                           " (the engine sees ROI-sized frames)",
                   std::to_string(c.roi_width));
        }
        if (c.roi_height != cfg.geometry.height) {
            k.fail("camera.roi.height", "must equal geometry.height = " + std::to_string(cfg.geometry.height) +
                                            " (the engine sees ROI-sized frames)",
                   std::to_string(c.roi_height));
        }
    }
    if (c.packet_size != 0) k.int_range(c.packet_size, 576, 16384, "camera.packet_size");
    k.int_range(c.buffers, 2, 64, "camera.buffers");
    k.ms_range(c.frame_timeout, 1, 600000, "camera.frame_timeout_ms");
    k.ms_range(c.reconnect_initial, 1, 600000, "camera.reconnect_initial_ms");
    k.ms_range(c.reconnect_max, 1, 600000, "camera.reconnect_max_ms");
    if (c.reconnect_initial > c.reconnect_max) {
        k.fail("camera.reconnect_initial_ms",
               "must be <= camera.reconnect_max_ms = " + std::to_string(c.reconnect_max.count()),
               std::to_string(c.reconnect_initial.count()));
    }

    // simulation
    const SimulationConfig& s = cfg.simulation;
    k.require(std::isfinite(s.frame_rate_hz) && s.frame_rate_hz > 0 && s.frame_rate_hz <= 1000,
              "simulation.frame_rate_hz", "must be in (0, 1000]", s.frame_rate_hz);
    k.require(is_ipv4_literal(s.interface_address), "simulation.interface_address", "must be an IPv4 address",
              s.interface_address);
    k.require(!s.serial.empty() && std::none_of(s.serial.begin(), s.serial.end(),
                                                [](char ch) { return static_cast<unsigned char>(ch) < ' '; }),
              "simulation.serial", "must be a non-empty name without control characters", s.serial);
    k.int_range(s.ring_frames, 1, 1000, "simulation.ring_frames");
    k.require(std::isfinite(s.wobble_mm) && s.wobble_mm >= 0, "simulation.wobble_mm", "must be >= 0", s.wobble_mm);
    k.positive(s.line_spacing_mm, "simulation.line_spacing_mm");
    k.require(std::isfinite(s.calibration_x_mm), "simulation.calibration_x_mm", "must be a finite number",
              s.calibration_x_mm);
    k.require(std::isfinite(s.heading_deg) && s.heading_deg > -45 && s.heading_deg < 45, "simulation.heading_deg",
              "must be within (-45, 45)", s.heading_deg);
    k.unit_interval(s.rust, "simulation.rust");
    k.unit_interval(s.scratches, "simulation.scratches");
    k.unit_interval(s.glare, "simulation.glare");
    k.unit_interval(s.flame, "simulation.flame");
    k.range(s.noise_sigma, 0, 128, "simulation.noise_sigma");

    // geometry
    const vision::CameraGeometry& g = cfg.geometry;
    k.int_range(g.width, 16, 8192, "geometry.width");
    k.int_range(g.height, 16, 8192, "geometry.height");
    k.positive(g.focal_px, "geometry.focal_px");
    k.positive(g.height_mm, "geometry.height_mm");
    k.require(std::isfinite(g.cx), "geometry.cx", "must be a finite number", g.cx);
    k.require(std::isfinite(g.cy), "geometry.cy", "must be a finite number", g.cy);
    k.require(g.pitch_deg > -60 && g.pitch_deg < 60, "geometry.pitch_deg", "must be within (-60, 60)", g.pitch_deg);
    if (const char* why = g.invalid_reason(); why != nullptr && *why != '\0') {
        k.fail("geometry", why, "pitch_deg " + format_number(g.pitch_deg) + ", focal_px " + format_number(g.focal_px) +
                                    ", cy " + format_number(g.cy) + ", " + std::to_string(g.width) + "x" +
                                    std::to_string(g.height));
    }

    // engine
    const EngineConfig& e = cfg.engine;
    k.positive(e.expected_spacing_mm, "engine.expected_spacing_mm");
    k.require(std::isfinite(e.spacing_sigma_rel) && e.spacing_sigma_rel > 0 && e.spacing_sigma_rel <= 1,
              "engine.spacing_sigma_rel", "must be in (0, 1]", e.spacing_sigma_rel);
    k.require(std::isfinite(e.torch_row) && e.torch_row < g.height, "engine.torch_row",
              "must be negative (bottom row) or < geometry.height = " + std::to_string(g.height),
              e.torch_row);
    k.require(std::isfinite(e.travel_mm_per_frame) && e.travel_mm_per_frame >= 0 && e.travel_mm_per_frame <= 1000,
              "engine.travel_mm_per_frame", "must be in [0, 1000]", e.travel_mm_per_frame);
    k.int_range(e.threads, 1, 64, "engine.threads");
    k.ms_range(e.stall_limit, 10, 600000, "engine.stall_limit_ms");

    // modbus
    const ModbusConfig& m = cfg.modbus;
    k.require(m.listen.host == "localhost" || is_ipv4_literal(m.listen.host), "modbus.listen",
              "HOST must be an IPv4 address or localhost", m.listen.host);
    k.ms_range(m.stale_limit, 10, 10000, "modbus.stale_limit_ms");
    k.count_range(m.max_connections, 1, 1024, "modbus.max_connections");
    // The register map offers these two (docs/registers.md, register 54).
    static constexpr std::array<const char*, 2> kOrders{"abcd", "cdab"};
    k.require(std::find_if(kOrders.begin(), kOrders.end(), [&](const char* o) { return m.float_word_order == o; }) !=
                  kOrders.end(),
              "modbus.float_word_order", "must be abcd or cdab", m.float_word_order);
    for (std::size_t i = 0; i < m.allowed_clients.size(); ++i) {
        k.require(is_ipv4_literal(m.allowed_clients[i]), "modbus.allowed_clients[" + std::to_string(i) + "]",
                  "must be an IPv4 address", m.allowed_clients[i]);
    }

    // http
    const HttpConfig& h = cfg.http;
    k.require(h.listen.host == "localhost" || is_ipv4_literal(h.listen.host), "http.listen",
              "HOST must be an IPv4 address or localhost", h.listen.host);
    k.count_range(h.max_connections, 1, 1024, "http.max_connections");
    k.ms_range(h.request_timeout, 1, 600000, "http.request_timeout_ms");
    k.count_range(h.max_request_bytes, 512, 1048576, "http.max_request_bytes");
    k.int_range(h.snapshot_quality, 1, 100, "http.snapshot_quality");
    if (same_socket(h.listen, m.listen)) {
        k.fail("http.listen", "must differ from modbus.listen = " + quoted(to_string(m.listen)),
               quoted(to_string(h.listen)));
    }

    // recording
    const RecordingConfig& rc = cfg.recording;
    k.require(rc.every.count() == 0 || (rc.every.count() >= 100 && rc.every.count() <= 86400000), "recording.every_ms",
              "must be 0 (off) or in [100, 86400000]", static_cast<double>(rc.every.count()));
    k.ms_range(rc.min_interval, 0, 3600000, "recording.min_interval_ms");
    k.count_range(rc.keep, 1, 100000, "recording.keep");

    // log_level: spdlog's names (spdlog::level::from_str accepts each of these).
    static constexpr std::array<const char*, 9> kLevels{"trace", "debug", "info",     "warn", "warning",
                                                        "error", "err",   "critical", "off"};
    k.require(std::find_if(kLevels.begin(), kLevels.end(), [&](const char* l) { return cfg.log_level == l; }) !=
                  kLevels.end(),
              "log_level", "must be one of trace, debug, info, warn, error, critical, off", cfg.log_level);
}

}  // namespace config_detail

void validate(const ServiceConfig& cfg) { config_detail::validate_with_origins(cfg, {}); }

}  // namespace seamtrack::service
