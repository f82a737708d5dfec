// The key table: one row per configuration key (config_keys.hpp says what
// reads it). A key's default is its member's initial value in ServiceConfig.
#include "service/config/config_keys.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>

#include "service/config/config_detail.hpp"

namespace seamtrack::service {

namespace {

using config_detail::Checker;
using config_detail::is_ipv4_literal;
using config_detail::looks_dotted_numeric;
using config_detail::quote_value;

constexpr double kInf = std::numeric_limits<double>::infinity();

// Ranges. Integer kinds: lo..hi. Real numbers: the bounds and the message.
constexpr ValueRange ints(double lo, double hi) { return ValueRange{true, lo, hi, false, false, std::nullopt, {}}; }
constexpr ValueRange ints_or(double also, double lo, double hi) {
    return ValueRange{true, lo, hi, false, false, also, {}};
}
constexpr ValueRange real(double lo, bool lo_open, double hi, bool hi_open, std::string_view what) {
    return ValueRange{true, lo, hi, lo_open, hi_open, std::nullopt, what};
}
constexpr ValueRange real_or(double also, double lo, bool lo_open, double hi, bool hi_open, std::string_view what) {
    return ValueRange{true, lo, hi, lo_open, hi_open, also, what};
}
constexpr ValueRange finite() { return real(-kInf, false, kInf, false, "must be a finite number"); }
constexpr ValueRange positive() { return real(0, true, kInf, false, "must be > 0"); }
constexpr ValueRange unit_interval() { return real(0, false, 1, false, "must be in [0, 1]"); }

#define MEMBER(expr) [](ServiceConfig& c) -> ValueRef { return &c.expr; }
#define SEED(expr) [](ServiceConfig& c) -> ValueRef { return SeedRef{&c.expr}; }
#define COUNT(expr) [](ServiceConfig& c) -> ValueRef { return CountRef{&c.expr}; }

// --- rules beyond a range --------------------------------------------------

void check_camera_source(const Checker& k, const ServiceConfig& cfg) {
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
}

bool genicam_name(const std::string& s) {
    return !s.empty() && std::all_of(s.begin(), s.end(), [](char c) {
        return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_';
    });
}

void check_pixel_format(const Checker& k, const ServiceConfig& cfg) {
    k.require(genicam_name(cfg.camera.pixel_format), "camera.pixel_format",
              "must be a GenICam PixelFormat name such as Mono8", cfg.camera.pixel_format);
}

// camera.roi as a whole: after its four keys.
void check_roi(const Checker& k, const ServiceConfig& cfg) {
    const CameraConfig& c = cfg.camera;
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
}

void check_reconnect_order(const Checker& k, const ServiceConfig& cfg) {
    const CameraConfig& c = cfg.camera;
    if (c.reconnect_initial > c.reconnect_max) {
        k.fail("camera.reconnect_initial_ms",
               "must be <= camera.reconnect_max_ms = " + std::to_string(c.reconnect_max.count()),
               std::to_string(c.reconnect_initial.count()));
    }
}

void check_interface_address(const Checker& k, const ServiceConfig& cfg) {
    const std::string& a = cfg.simulation.interface_address;
    k.require(is_ipv4_literal(a), "simulation.interface_address", "must be an IPv4 address", a);
}

void check_serial(const Checker& k, const ServiceConfig& cfg) {
    const std::string& s = cfg.simulation.serial;
    k.require(!s.empty() && std::none_of(s.begin(), s.end(), [](char ch) { return static_cast<unsigned char>(ch) < ' '; }),
              "simulation.serial", "must be a non-empty name without control characters", s);
}

// geometry as a whole: after its keys.
void check_geometry(const Checker& k, const ServiceConfig& cfg) {
    const vision::CameraGeometry& g = cfg.geometry;
    if (const char* why = g.invalid_reason(); why != nullptr && *why != '\0') {
        k.fail("geometry", why, "pitch_deg " + config_detail::format_number(g.pitch_deg) + ", focal_px " +
                                    config_detail::format_number(g.focal_px) + ", cy " +
                                    config_detail::format_number(g.cy) + ", " + std::to_string(g.width) + "x" +
                                    std::to_string(g.height));
    }
}

void check_torch_row(const Checker& k, const ServiceConfig& cfg) {
    const double row = cfg.engine.torch_row;
    k.require(std::isfinite(row) && row < cfg.geometry.height, "engine.torch_row",
              "must be negative (bottom row) or < geometry.height = " + std::to_string(cfg.geometry.height), row);
}

void check_listen_host(const Checker& k, const ListenAddress& a, const char* key) {
    k.require(a.host == "localhost" || is_ipv4_literal(a.host), key, "HOST must be an IPv4 address or localhost",
              a.host);
}
void check_modbus_listen(const Checker& k, const ServiceConfig& cfg) {
    check_listen_host(k, cfg.modbus.listen, "modbus.listen");
}
void check_http_listen(const Checker& k, const ServiceConfig& cfg) {
    check_listen_host(k, cfg.http.listen, "http.listen");
}

void check_float_word_order(const Checker& k, const ServiceConfig& cfg) {
    // The register map offers these two (docs/registers.md, register 54).
    static constexpr std::array<const char*, 2> kOrders{"abcd", "cdab"};
    const std::string& o = cfg.modbus.float_word_order;
    k.require(std::find_if(kOrders.begin(), kOrders.end(), [&](const char* x) { return o == x; }) != kOrders.end(),
              "modbus.float_word_order", "must be abcd or cdab", o);
}

// An allow-list: IPv4 literals (the same rule for Modbus and the HTTP write endpoints).
void check_ipv4_list(const Checker& k, const std::vector<std::string>& clients, const std::string& key) {
    for (std::size_t i = 0; i < clients.size(); ++i) {
        k.require(is_ipv4_literal(clients[i]), key + "[" + std::to_string(i) + "]", "must be an IPv4 address",
                  clients[i]);
    }
}

void check_allowed_clients(const Checker& k, const ServiceConfig& cfg) {
    check_ipv4_list(k, cfg.modbus.allowed_clients, "modbus.allowed_clients");
}

void check_write_allowed_clients(const Checker& k, const ServiceConfig& cfg) {
    check_ipv4_list(k, cfg.http.write_allowed_clients, "http.write_allowed_clients");
}

bool same_socket(const ListenAddress& a, const ListenAddress& b) {
    if (a.port == 0 || b.port == 0 || a.port != b.port) return false;
    const std::string ha = bind_host(a), hb = bind_host(b);
    return ha == hb || ha == "0.0.0.0" || hb == "0.0.0.0";
}

// http as a whole: after its keys.
void check_http_vs_modbus(const Checker& k, const ServiceConfig& cfg) {
    if (same_socket(cfg.http.listen, cfg.modbus.listen)) {
        k.fail("http.listen", "must differ from modbus.listen = " + quote_value(to_string(cfg.modbus.listen)),
               quote_value(to_string(cfg.http.listen)));
    }
}

void check_log_level(const Checker& k, const ServiceConfig& cfg) {
    // spdlog's names (spdlog::level::from_str accepts each of these).
    static constexpr std::array<const char*, 9> kLevels{"trace", "debug", "info",     "warn", "warning",
                                                        "error", "err",   "critical", "off"};
    k.require(std::find_if(kLevels.begin(), kLevels.end(), [&](const char* l) { return cfg.log_level == l; }) !=
                  kLevels.end(),
              "log_level", "must be one of trace, debug, info, warn, error, critical, off", cfg.log_level);
}

void check_job_name(const Checker& k, const ServiceConfig& cfg, const JobConfig& job, const std::string& at) {
    k.require(!job.name.empty() && std::none_of(job.name.begin(), job.name.end(),
                                                [](char ch) { return static_cast<unsigned char>(ch) < ' '; }),
              at + ".name", "must be a non-empty name without control characters", job.name);
    if (job.name == job_zero(cfg).name)
        k.fail(at + ".name", "is job 0's name (the top-level settings)", quote_value(job.name));
    for (const JobConfig& other : cfg.jobs) {
        if (&other == &job) break;
        if (other.name == job.name) k.fail(at + ".name", "names a job listed before", quote_value(job.name));
    }
}

void check_job_torch_row(const Checker& k, const ServiceConfig& cfg, const JobConfig& job, const std::string& at) {
    k.require(std::isfinite(job.torch_row) && job.torch_row < cfg.geometry.height, at + ".torch_row",
              "must be negative (bottom row) or < geometry.height = " + std::to_string(cfg.geometry.height),
              job.torch_row);
}

bool is_simulated(const ServiceConfig& cfg) { return cfg.camera.kind == CameraKind::kSimulated; }
bool is_not_simulated(const ServiceConfig& cfg) { return !is_simulated(cfg); }

// clang-format off
const ConfigKey kKeys[] = {
    // camera
    {.path = "camera.source", .member = [](ServiceConfig& c) -> ValueRef { return CameraSourceRef{&c.camera}; },
     .check = check_camera_source, .flag = "--camera", .flag_value = "sim|IP|DEVICE-ID|file:PATH",
     .flag_help = "Frame source: sim (simulated GigE camera), an IPv4 address or an Aravis device id (GigE camera), "
                  "or file:PATH (dataset/image folder or video)",
     .flag_position = 1, .comment = "sim, an IPv4 address or device id of a GigE camera, or file:PATH"},
    {.path = "camera.pixel_format", .member = MEMBER(camera.pixel_format), .check = check_pixel_format,
     .comment = "GenICam PixelFormat requested from a GigE camera"},
    {.path = "camera.exposure_us", .member = MEMBER(camera.exposure_us),
     .range = real_or(-1, 0, true, 1e7, false, "must be in (0, 10000000] or -1 (leave the camera's value)"),
     .comment = "exposure time in microseconds; -1 leaves the camera's value"},
    {.path = "camera.gain", .member = MEMBER(camera.gain),
     .range = real_or(-1, 0, false, 1000, false, "must be in [0, 1000] or -1 (leave the camera's value)"),
     .comment = "analog gain; -1 leaves the camera's value"},
    {.path = "camera.frame_rate_hz", .member = MEMBER(camera.frame_rate_hz),
     .range = real_or(-1, 0, true, 1000, false, "must be in (0, 1000] or -1 (leave the camera's value)"),
     .flag = "--fps", .flag_value = "HZ",
     .flag_help = "Frame rate: simulation.frame_rate_hz for sim, camera.frame_rate_hz otherwise",
     .flag_position = 4, .flag_applies = is_not_simulated,
     .comment = "acquisition frame rate; -1 leaves the camera's value (files: their own rate)"},
    {.path = "camera.roi.x", .member = MEMBER(camera.roi_x), .range = ints(0, 8191),
     .comment = "sensor ROI left edge (0 while width is 0)"},
    {.path = "camera.roi.y", .member = MEMBER(camera.roi_y), .range = ints(0, 8191),
     .comment = "sensor ROI top edge (0 while width is 0)"},
    {.path = "camera.roi.width", .member = MEMBER(camera.roi_width), .range = ints(0, 8192),
     .comment = "sensor ROI width: 0 = geometry.width, else equal to it"},
    {.path = "camera.roi.height", .member = MEMBER(camera.roi_height), .range = ints(0, 8192),
     .comment = "sensor ROI height: 0 = geometry.height, else equal to it"},
    {.path = "camera.packet_size", .member = MEMBER(camera.packet_size), .range = ints_or(0, 576, 16384),
     .comment = "GigE stream packet size in bytes; 0 negotiates it"},
    {.path = "camera.buffers", .member = MEMBER(camera.buffers), .range = ints(2, 64),
     .comment = "stream buffers queued in Aravis"},
    {.path = "camera.frame_timeout_ms", .member = MEMBER(camera.frame_timeout), .range = ints(1, 600000),
     .comment = "no frame for this long while streaming = camera lost"},
    {.path = "camera.reconnect_initial_ms", .member = MEMBER(camera.reconnect_initial), .range = ints(1, 600000),
     .comment = "first reconnect wait (<= reconnect_max_ms)"},
    {.path = "camera.reconnect_max_ms", .member = MEMBER(camera.reconnect_max), .range = ints(1, 600000),
     .comment = "longest reconnect wait (the back-off doubles up to it)"},
    {.path = "camera.loop", .member = MEMBER(camera.loop), .comment = "file: sources start again at the end"},

    // simulation
    {.path = "simulation.frame_rate_hz", .member = MEMBER(simulation.frame_rate_hz),
     .range = real(0, true, 1000, false, "must be in (0, 1000]"), .flag = "--fps",
     .flag_applies = is_simulated, .comment = "frames per second served by the simulated camera"},
    {.path = "simulation.interface_address", .member = MEMBER(simulation.interface_address),
     .check = check_interface_address, .comment = "IPv4 address the fake camera binds to"},
    {.path = "simulation.serial", .member = MEMBER(simulation.serial), .check = check_serial,
     .comment = "the fake camera's serial number"},
    {.path = "simulation.ring_frames", .member = MEMBER(simulation.ring_frames), .range = ints(1, 1000),
     .comment = "frames rendered at start and served in a loop"},
    {.path = "simulation.wobble_mm", .member = MEMBER(simulation.wobble_mm),
     .range = real(0, false, kInf, false, "must be >= 0"), .comment = "lateral sway of the path over one ring"},
    {.path = "simulation.seed", .member = SEED(simulation.seed), .comment = "random seed of the scene"},
    {.path = "simulation.line_spacing_mm", .member = MEMBER(simulation.line_spacing_mm), .range = positive(),
     .comment = "calibration line to groove spacing on the plate"},
    {.path = "simulation.calibration_x_mm", .member = MEMBER(simulation.calibration_x_mm), .range = finite(),
     .comment = "lateral position of the calibration line under the lens"},
    {.path = "simulation.heading_deg", .member = MEMBER(simulation.heading_deg),
     .range = real(-45, true, 45, true, "must be within (-45, 45)"),
     .comment = "path direction against the travel direction"},
    {.path = "simulation.groove", .member = MEMBER(simulation.groove), .comment = "engraved or bevel"},
    {.path = "simulation.rust", .member = MEMBER(simulation.rust), .range = unit_interval(),
     .comment = "rust patches"},
    {.path = "simulation.scratches", .member = MEMBER(simulation.scratches), .range = unit_interval(),
     .comment = "scratches"},
    {.path = "simulation.glare", .member = MEMBER(simulation.glare), .range = unit_interval(),
     .comment = "glare blobs"},
    {.path = "simulation.flame", .member = MEMBER(simulation.flame), .range = unit_interval(),
     .comment = "flame glare and sparks"},
    {.path = "simulation.noise_sigma", .member = MEMBER(simulation.noise_sigma),
     .range = real(0, false, 128, false, "must be 0..128"), .comment = "sensor noise in grey levels"},

    // geometry
    {.path = "geometry.focal_px", .member = MEMBER(geometry.focal_px), .range = positive(),
     .comment = "focal length in pixels"},
    {.path = "geometry.cx", .member = MEMBER(geometry.cx), .range = finite(), .comment = "principal point x"},
    {.path = "geometry.cy", .member = MEMBER(geometry.cy), .range = finite(), .comment = "principal point y"},
    {.path = "geometry.height_mm", .member = MEMBER(geometry.height_mm), .range = positive(),
     .comment = "lens to plate distance"},
    {.path = "geometry.pitch_deg", .member = MEMBER(geometry.pitch_deg),
     .range = real(-60, true, 60, true, "must be within (-60, 60)"),
     .comment = "camera tilt: 0 straight down, > 0 forward"},
    {.path = "geometry.width", .member = MEMBER(geometry.width), .range = ints(16, 8192),
     .comment = "frame width in pixels"},
    {.path = "geometry.height", .member = MEMBER(geometry.height), .range = ints(16, 8192),
     .comment = "frame height in pixels"},
    {.path = "geometry.k1", .member = MEMBER(geometry.k1), .range = finite(),
     .comment = "lens distortion, radial r^2 (seamtrack calibrate; all 0 = none)"},
    {.path = "geometry.k2", .member = MEMBER(geometry.k2), .range = finite(), .comment = "lens distortion, radial r^4"},
    {.path = "geometry.p1", .member = MEMBER(geometry.p1), .range = finite(), .comment = "lens distortion, tangential"},
    {.path = "geometry.p2", .member = MEMBER(geometry.p2), .range = finite(), .comment = "lens distortion, tangential"},
    {.path = "geometry.k3", .member = MEMBER(geometry.k3), .range = finite(), .comment = "lens distortion, radial r^6"},

    // engine
    {.path = "engine.expected_spacing_mm", .member = MEMBER(engine.expected_spacing_mm), .range = positive(),
     .flag = "--expected-spacing-mm", .flag_value = "MM",
     .flag_help = "Calibration-to-groove spacing prior (engine.expected_spacing_mm)", .flag_position = 7,
     .comment = "prior of the calibration-to-groove spacing (the PLC may override it)"},
    {.path = "engine.spacing_sigma_rel", .member = MEMBER(engine.spacing_sigma_rel),
     .range = real(0, true, 1, false, "must be in (0, 1]"), .comment = "width of that prior, relative"},
    {.path = "engine.max_line_width_mm", .member = MEMBER(engine.max_line_width_mm),
     .range = real(0, true, 10, false, "must be in (0, 10]"),
     .comment = "widest calibration line or engraved groove, edge to edge; a wider band is read as a bevel"},
    {.path = "engine.max_bevel_width_mm", .member = MEMBER(engine.max_bevel_width_mm),
     .range = real(0, true, 40, false, "must be in (0, 40]"),
     .comment = "widest bevel band, plate edge to kerf: how far left of the band's far edge its facing edge is sought"},
    {.path = "engine.torch_row", .member = MEMBER(engine.torch_row), .check = check_torch_row,
     .flag = "--torch-row", .flag_value = "ROW", .flag_help = "Image row of the torch; <0: bottom row (engine.torch_row)",
     .flag_position = 6, .comment = "image row of the torch; negative = the bottom row"},
    {.path = "engine.travel_mm_per_frame", .member = MEMBER(engine.travel_mm_per_frame),
     .range = real(0, false, 1000, false, "must be in [0, 1000]"),
     .comment = "plate travel per frame when the PLC gives no travel speed"},
    {.path = "engine.seed", .member = SEED(engine.seed), .comment = "random seed of the detector and tracker"},
    {.path = "engine.threads", .member = MEMBER(engine.threads), .range = ints(1, 64), .flag = "--threads",
     .flag_value = "N", .flag_help = "OpenCV threads for the engine (engine.threads)", .flag_position = 8,
     .comment = "OpenCV threads used by the engine"},
    {.path = "engine.min_confidence", .member = MEMBER(engine.min_confidence), .range = unit_interval(),
     .comment = "both lines at least this confidence for a valid result (job 0's confidence threshold)"},
    {.path = "engine.stall_limit_ms", .member = MEMBER(engine.stall_limit), .range = ints(10, 600000),
     .comment = "engine busy on one frame for longer = stalled (fault)"},
    {.path = "engine.spacing_warning_share", .member = MEMBER(engine.spacing_warning_share),
     .range = real(0, true, 1, false, "must be in (0, 1]"),
     .comment = "spacing self-check: measured/expected spacing off by more than this share = calibration warning"},
    {.path = "engine.spacing_warning_frames", .member = MEMBER(engine.spacing_warning_frames),
     .range = ints(3, 100000),
     .comment = "spacing self-check: valid tracked frames whose median spacing is compared"},

    // modbus
    {.path = "modbus.listen", .member = MEMBER(modbus.listen), .check = check_modbus_listen,
     .flag = "--modbus-listen", .flag_value = "HOST:PORT", .flag_help = "Modbus TCP server address (modbus.listen)",
     .flag_position = 2, .comment = "HOST:PORT of the Modbus TCP server"},
    {.path = "modbus.stale_limit_ms", .member = MEMBER(modbus.stale_limit), .range = ints(10, 10000),
     .comment = "results older than this are published as not valid"},
    {.path = "modbus.max_connections", .member = COUNT(modbus.max_connections), .range = ints(1, 1024),
     .comment = "simultaneous client connections"},
    {.path = "modbus.float_word_order", .member = MEMBER(modbus.float_word_order), .check = check_float_word_order,
     .comment = "abcd (high word first) or cdab"},
    {.path = "modbus.allowed_clients", .member = MEMBER(modbus.allowed_clients), .check = check_allowed_clients,
     .comment = "IPv4 addresses allowed to connect; empty = everyone"},

    // http
    {.path = "http.listen", .member = MEMBER(http.listen), .check = check_http_listen, .flag = "--http-listen",
     .flag_value = "HOST:PORT", .flag_help = "HTTP server address (http.listen)", .flag_position = 3,
     .comment = "HOST:PORT of the HTTP server (not modbus.listen)"},
    {.path = "http.max_connections", .member = COUNT(http.max_connections), .range = ints(1, 1024),
     .comment = "simultaneous connections"},
    {.path = "http.request_timeout_ms", .member = MEMBER(http.request_timeout), .range = ints(1, 600000),
     .comment = "a request must arrive completely within this time"},
    {.path = "http.max_request_bytes", .member = COUNT(http.max_request_bytes), .range = ints(512, 1048576),
     .comment = "largest request accepted (request line + headers)"},
    {.path = "http.snapshot_quality", .member = MEMBER(http.snapshot_quality), .range = ints(1, 100),
     .reloadable = true, .comment = "JPEG quality of /snapshot.jpg"},
    {.path = "http.allow_write", .member = MEMBER(http.allow_write),
     .comment = "allow the write endpoints (POST /record); false = 403"},
    {.path = "http.write_allowed_clients", .member = MEMBER(http.write_allowed_clients),
     .check = check_write_allowed_clients,
     .comment = "IPv4 addresses allowed to use them; empty = everyone"},
    {.path = "http.write_min_interval_ms", .member = MEMBER(http.write_min_interval), .range = ints(0, 3600000),
     .comment = "at most one write request per this long (429)"},

    // recording
    {.path = "recording.dir", .member = MEMBER(recording.dir), .reloadable = true,
     .comment = "folder for snapshot files; \"\" = off"},
    {.path = "recording.on_invalid", .member = MEMBER(recording.on_invalid), .reloadable = true,
     .comment = "write the frame whose result turned from valid to not valid"},
    {.path = "recording.every_ms", .member = MEMBER(recording.every),
     .range = real_or(0, 100, false, 86400000, false, "must be 0 (off) or in [100, 86400000]"), .reloadable = true,
     .comment = "also one every this long; 0 = not periodic"},
    {.path = "recording.min_interval_ms", .member = MEMBER(recording.min_interval), .range = ints(0, 3600000),
     .reloadable = true, .comment = "at most one on_invalid file per this long"},
    {.path = "recording.keep", .member = COUNT(recording.keep), .range = ints(1, 100000), .reloadable = true,
     .comment = "newest files kept in dir"},
    {.path = "recording.sequences_dir", .member = MEMBER(recording.sequences_dir), .reloadable = true,
     .comment = "folder for recordings in the dataset format; \"\" = off"},
    {.path = "recording.pretrigger_s", .member = MEMBER(recording.pretrigger_s),
     .range = real(0, false, 60, false, "must be in [0, 60]"), .reloadable = true,
     .comment = "seconds before the trigger kept in memory"},
    {.path = "recording.pretrigger_mb", .member = COUNT(recording.pretrigger_mb), .range = ints(0, 4096),
     .reloadable = true, .comment = "memory for them at most, MB; 0 = no pre-trigger"},
    {.path = "recording.max_seconds", .member = MEMBER(recording.max_seconds),
     .range = real(0, true, 3600, false, "must be in (0, 3600]"), .reloadable = true,
     .comment = "longest recording POST /record accepts"},
    {.path = "recording.sequence_on_invalid", .member = MEMBER(recording.sequence_on_invalid), .reloadable = true,
     .comment = "record around each valid -> not valid transition"},
    {.path = "recording.sequence_after_s", .member = MEMBER(recording.sequence_after_s),
     .range = real(0, false, 600, false, "must be in [0, 600]"), .reloadable = true,
     .comment = "that recording goes on this long after it"},
    {.path = "recording.sequences_keep", .member = COUNT(recording.sequences_keep), .range = ints(1, 10000),
     .reloadable = true, .comment = "newest recordings kept"},
    {.path = "recording.sequences_max_mb", .member = COUNT(recording.sequences_max_mb), .range = ints(1, 10000000),
     .reloadable = true, .comment = "disk used by recordings at most, MB"},

    {.path = "log_level", .member = MEMBER(log_level), .check = check_log_level, .reloadable = true,
     .flag = "--log-level", .flag_value = "LEVEL", .flag_help = "trace|debug|info|warn|error|critical|off (log_level)",
     .flag_position = 5, .comment = "trace, debug, info, warn, error, critical or off"},
};
#define JOB(expr) [](JobConfig& j) -> ValueRef { return &j.expr; }
const JobKey kJobKeys[] = {
    {.name = "name", .member = JOB(name), .check = check_job_name,
     .comment = "what the plant calls it (shown on /status and the live page)"},
    {.name = "expected_spacing_mm", .member = JOB(expected_spacing_mm), .range = positive(),
     .comment = "calibration-to-groove spacing prior of this plate type"},
    {.name = "spacing_sigma_rel", .member = JOB(spacing_sigma_rel),
     .range = real(0, true, 1, false, "must be in (0, 1]"), .comment = "width of that prior, relative"},
    {.name = "groove", .member = JOB(groove), .comment = "auto, engraved or bevel"},
    {.name = "line_order", .member = JOB(line_order),
     .comment = "right: the groove right of the calibration line in the image; left: mirrored"},
    {.name = "torch_row", .member = JOB(torch_row), .check = check_job_torch_row,
     .comment = "image row of the torch; negative = the bottom row"},
    {.name = "min_confidence", .member = JOB(min_confidence), .range = unit_interval(),
     .comment = "both lines at least this confidence for a valid result"},
};
#undef JOB
// clang-format on

#undef MEMBER
#undef SEED
#undef COUNT

// Rules over a whole section, after its keys.
struct SectionRule {
    std::string_view path;
    void (*check)(const Checker&, const ServiceConfig&);
};
constexpr SectionRule kSectionRules[] = {
    {"camera.roi", check_roi},
    {"camera", check_reconnect_order},
    {"geometry", check_geometry},
    {"http", check_http_vs_modbus},
};

ConfigSection build_tree() {
    ConfigSection root;
    for (const ConfigKey& key : kKeys) {
        ConfigSection* at = &root;
        std::string_view rest = key.path;
        for (auto dot = rest.find('.'); dot != std::string_view::npos; dot = rest.find('.')) {
            const std::string name(rest.substr(0, dot));
            rest.remove_prefix(dot + 1);
            auto it = std::find_if(at->children.begin(), at->children.end(),
                                   [&](const ConfigSection& s) { return s.key == nullptr && s.name == name; });
            if (it == at->children.end()) {
                ConfigSection s;
                s.name = name;
                s.path = at->path.empty() ? name : at->path + "." + name;
                for (const SectionRule& r : kSectionRules) {
                    if (r.path == s.path) s.check = r.check;
                }
                at->children.push_back(std::move(s));
                it = at->children.end() - 1;
            }
            at = &*it;
        }
        ConfigSection leaf;
        leaf.name = std::string(rest);
        leaf.path = std::string(key.path);
        leaf.key = &key;
        at->children.push_back(std::move(leaf));
    }
    return root;
}

}  // namespace

std::span<const ConfigKey> config_keys() { return kKeys; }
std::span<const JobKey> job_keys() { return kJobKeys; }

const ConfigKey* find_config_key(std::string_view path) {
    for (const ConfigKey& k : kKeys) {
        if (k.path == path) return &k;
    }
    return nullptr;
}

const ConfigSection& config_tree() {
    static const ConfigSection tree = build_tree();
    return tree;
}

ValueRef value_ref(const ConfigKey& key, ServiceConfig& cfg) { return key.member(cfg); }

std::string value_text(const ConfigKey& key, const ServiceConfig& cfg) {
    // The accessor only takes the member's address; nothing is written here.
    return value_text(key.member(const_cast<ServiceConfig&>(cfg)));
}

std::string job_value_text(const JobKey& key, const JobConfig& job) {
    return value_text(key.member(const_cast<JobConfig&>(job)));  // read only
}

std::string jobs_text(const ServiceConfig& cfg) {
    std::string out = "[";
    for (std::size_t i = 0; i < cfg.jobs.size(); ++i) {
        out += i ? ", {" : "{";
        for (std::size_t k = 0; k < std::size(kJobKeys); ++k)
            out += (k ? ", " : "") + std::string(kJobKeys[k].name) + ": " + job_value_text(kJobKeys[k], cfg.jobs[i]);
        out += "}";
    }
    return out + "]";
}

std::string value_text(const ValueRef& ref) {
    using config_detail::format_number;
    struct Emit {
        std::string operator()(double* v) const { return format_number(*v); }
        std::string operator()(int* v) const { return std::to_string(*v); }
        std::string operator()(SeedRef v) const { return std::to_string(*v.value); }
        std::string operator()(CountRef v) const { return std::to_string(*v.value); }
        std::string operator()(std::chrono::milliseconds* v) const { return std::to_string(v->count()); }
        std::string operator()(bool* v) const { return *v ? "true" : "false"; }
        std::string operator()(std::string* v) const { return quote_value(*v); }
        std::string operator()(std::vector<std::string>* v) const {
            std::string out = "[";
            for (std::size_t i = 0; i < v->size(); ++i) out += (i ? ", " : "") + quote_value((*v)[i]);
            return out + "]";
        }
        std::string operator()(ListenAddress* v) const { return quote_value(to_string(*v)); }
        std::string operator()(CameraSourceRef v) const { return quote_value(v.camera->source); }
        std::string operator()(vision::GrooveStyle* v) const {
            return *v == vision::GrooveStyle::kBevel ? "bevel" : "engraved";
        }
        std::string operator()(LineOrder* v) const { return *v == LineOrder::kGrooveLeft ? "left" : "right"; }
        std::string operator()(JobGroove* v) const {
            switch (*v) {
                case JobGroove::kEngraved: return "engraved";
                case JobGroove::kBevel: return "bevel";
                case JobGroove::kAuto: break;
            }
            return "auto";
        }
    };
    return std::visit(Emit{}, ref);
}

std::string default_text(const ConfigKey& key) {
    static const ServiceConfig defaults;
    return value_text(key, defaults);
}

std::vector<std::pair<std::string, std::string>> config_values(const ServiceConfig& cfg) {
    std::vector<std::pair<std::string, std::string>> out;
    out.reserve(std::size(kKeys) + 1);
    for (const ConfigKey& k : kKeys) out.emplace_back(std::string(k.path), value_text(k, cfg));
    out.emplace_back("jobs", jobs_text(cfg));
    return out;
}

JobConfig job_zero(const ServiceConfig& cfg) {
    JobConfig j;
    j.name = "default";
    j.expected_spacing_mm = cfg.engine.expected_spacing_mm;
    j.spacing_sigma_rel = cfg.engine.spacing_sigma_rel;
    j.torch_row = cfg.engine.torch_row;
    j.min_confidence = cfg.engine.min_confidence;
    return j;
}

std::size_t job_count(const ServiceConfig& cfg) { return 1 + cfg.jobs.size(); }

JobConfig job_at(const ServiceConfig& cfg, std::size_t n) {
    if (n == 0) return job_zero(cfg);
    if (n > cfg.jobs.size()) throw std::out_of_range("job " + std::to_string(n) + " is not configured");
    return cfg.jobs[n - 1];
}

}  // namespace seamtrack::service
