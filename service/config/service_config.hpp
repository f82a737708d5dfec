// Everything seamtrackd can be told, with its defaults. Filled from a YAML
// file (deploy/seamtrack.yaml documents every key) and then overridden by
// command-line flags. validate() refuses bad values with a message naming the
// key ("geometry.focal_px: must be > 0, got -3"). The keys themselves (YAML
// path, member, range, reloadable, flag) are the table in config_keys.hpp.
#pragma once

#include <chrono>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "sim/scene_generator.hpp"
#include "vision/camera_geometry.hpp"

namespace seamtrack::service {

class ConfigError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

struct ListenAddress {
    std::string host = "127.0.0.1";  // IPv4 literal (or "localhost")
    std::uint16_t port = 0;           // 0 = ephemeral (the OS picks one; for tests)
    bool operator==(const ListenAddress&) const = default;
};
// "HOST:PORT".
std::string to_string(const ListenAddress& address);
// The IPv4 address to bind ("localhost" is 127.0.0.1).
std::string bind_host(const ListenAddress& address);

enum class CameraKind : std::uint8_t { kSimulated, kGigE, kFiles };

// camera: in YAML, `camera.source` is "sim", an IPv4 address, a device id, or
// "file:PATH"; the same string as --camera.
struct CameraConfig {
    CameraKind kind = CameraKind::kSimulated;
    std::string source = "sim";       // as given
    std::string address;              // GigE: IPv4 address or Aravis device id
    std::string path;                 // files: dataset folder, image folder or video file
    std::string pixel_format = "Mono8";
    double exposure_us = -1;          // <0: leave the camera's value
    double gain = -1;                 // <0: leave the camera's value
    double frame_rate_hz = -1;        // <0: leave the camera's value (sim / files: their own default)
    int roi_x = 0, roi_y = 0, roi_width = 0, roi_height = 0;  // width/height 0: the geometry's size
    int packet_size = 0;              // 0: negotiate (Aravis auto packet size)
    int buffers = 8;                  // Aravis stream buffers
    std::chrono::milliseconds frame_timeout{500};   // no frame for this long while streaming = lost
    std::chrono::milliseconds reconnect_initial{250};
    std::chrono::milliseconds reconnect_max{4000};
    bool loop = true;                 // files: start again at the end
    bool operator==(const CameraConfig&) const = default;
};

// The simulated GigE camera: an Aravis fake GigE Vision camera inside the
// process on 127.0.0.1 serving scene-generator frames (the geometry below).
struct SimulationConfig {
    double frame_rate_hz = 30;
    std::string interface_address = "127.0.0.1";
    std::string serial = "SEAMTRACK-SIM";
    int ring_frames = 48;             // frames rendered at start and served in a loop
    double wobble_mm = 1.5;           // lateral sway of the path over one ring (0 = still)
    std::uint64_t seed = 7;
    // The scene (camera geometry comes from `geometry`).
    double line_spacing_mm = 35.0;
    double calibration_x_mm = -17.0;
    double heading_deg = 0;
    vision::GrooveStyle groove = vision::GrooveStyle::kEngraved;
    double rust = 0.5, scratches = 0.5, glare = 0.3, flame = 0.0, noise_sigma = 4.0;
    bool operator==(const SimulationConfig&) const = default;
};

struct EngineConfig {
    double expected_spacing_mm = 35.0;  // prior mu (the PLC may override it)
    double spacing_sigma_rel = 0.12;
    double max_line_width_mm = 1.6;     // widest scribed line / engraved groove (vision::DetectorConfig)
    double max_bevel_width_mm = 13.0;   // widest bevel band, plate edge to kerf (vision::DetectorConfig)
    double torch_row = -1;              // image row of the torch; <0: bottom row
    double travel_mm_per_frame = 1.5;   // when the PLC gives no travel speed
    std::uint64_t seed = 1;
    int threads = 1;                    // OpenCV threads for the engine
    std::chrono::milliseconds stall_limit{500};  // engine busy on one frame longer = stalled (fault)
    // Spacing self-check: the median measured spacing over this many valid tracked
    // frames differing from the prior by more than this share = calibration warning.
    double spacing_warning_share = 0.1;
    int spacing_warning_frames = 30;
    double min_confidence = 0.5;        // both lines at least this for "found" (valid); job 0's threshold
    bool operator==(const EngineConfig&) const = default;
};

// A job (issue 14, point 6): what changes between plate and groove types, so the
// PLC can load one by number (register 70) as with a commercial sensor's job
// change. Job 0 is the top-level engine settings; `jobs:` lists jobs 1, 2, ...
enum class LineOrder : std::uint8_t {
    kGrooveRight,  // the groove right of the calibration line in the image (the dataset convention)
    kGrooveLeft,   // mirrored setup: the frame is flipped before the engine, results mapped back
};
enum class JobGroove : std::uint8_t {
    kAuto,      // the detector tells an engraved line from a bevel band by its width
    kEngraved,  // no bevel: the bevel facing-edge search is off
    kBevel,     // a bevel: the facing-edge search reaches engine.max_bevel_width_mm (as auto)
};
struct JobConfig {
    std::string name = "default";
    double expected_spacing_mm = 35.0;  // the spacing prior of this plate type
    double spacing_sigma_rel = 0.12;    // its width, relative
    JobGroove groove = JobGroove::kAuto;
    LineOrder line_order = LineOrder::kGrooveRight;
    double torch_row = -1;              // image row of the torch; <0: bottom row
    double min_confidence = 0.5;        // both lines at least this for "found" (valid)
    bool operator==(const JobConfig&) const = default;
};

struct ModbusConfig {
    ListenAddress listen{"127.0.0.1", 1502};
    std::chrono::milliseconds stale_limit{200};
    std::size_t max_connections = 16;
    std::string float_word_order = "abcd";  // abcd | cdab
    std::vector<std::string> allowed_clients;  // IPv4 literals; empty = everyone
    bool operator==(const ModbusConfig&) const = default;
};

struct HttpConfig {
    ListenAddress listen{"127.0.0.1", 8080};
    std::size_t max_connections = 32;
    std::chrono::milliseconds request_timeout{5000};
    std::size_t max_request_bytes = 8192;
    int snapshot_quality = 80;          // JPEG quality 1..100
    // Write endpoints (POST /record): refused (403) unless allowed, and then only from these
    // IPv4 addresses (empty = everyone, as modbus.allowed_clients); at most one per interval (429).
    bool allow_write = false;
    std::vector<std::string> write_allowed_clients{"127.0.0.1"};
    std::chrono::milliseconds write_min_interval{2000};
    bool operator==(const HttpConfig&) const = default;
};

// recording: JPEG snapshots written to disk for later diagnosis (off while dir
// is ""). A write that fails (disk full, unwritable dir) is counted and logged;
// it never stops or slows the engine.
struct RecordingConfig {
    std::string dir;                                 // "" = off
    bool on_invalid = true;                          // the frame whose result turned valid -> not valid
    std::chrono::milliseconds every{0};              // also one every this long (0 = not periodic)
    std::chrono::milliseconds min_interval{1000};    // at most one on_invalid file per this long
    std::size_t keep = 200;                          // newest files kept in dir; older ones are deleted
    // Recordings in the dataset format (POST /record, or around valid -> not valid), each a
    // folder in sequences_dir ("" = off): frames as PNG, results.csv, the engine's start state.
    std::string sequences_dir;
    double pretrigger_s = 2;                         // frames before the trigger kept in memory ...
    std::size_t pretrigger_mb = 64;                  // ... at most this much (0 = no pre-trigger)
    double max_seconds = 60;                         // longest POST /record?seconds=N
    bool sequence_on_invalid = false;                // record around each valid -> not valid
    double sequence_after_s = 2;                     // ... for this long after it
    std::size_t sequences_keep = 20;                 // newest recordings kept
    std::size_t sequences_max_mb = 2048;             // and at most this much on disk
    bool operator==(const RecordingConfig&) const = default;
};

struct ServiceConfig {
    std::string config_file;            // "" = defaults only
    CameraConfig camera;
    SimulationConfig simulation;
    vision::CameraGeometry geometry{1700.0, 383.5, 287.5, 260.0, 0.0, 768, 576, 0.0, 0.0, 0.0, 0.0, 0.0};
    EngineConfig engine;
    ModbusConfig modbus;
    HttpConfig http;
    RecordingConfig recording;
    std::string log_level = "info";     // trace debug info warn error critical off
    // Jobs 1..N (job 0 is job_zero(): the top-level engine settings). A field a job
    // leaves out is job 0's value as the file gives it.
    std::vector<JobConfig> jobs;
};
// Job 0, the default job: engine.expected_spacing_mm, spacing_sigma_rel, torch_row,
// min_confidence; groove auto, groove right of the calibration line.
JobConfig job_zero(const ServiceConfig& cfg);
inline constexpr std::size_t kMaxJobs = 255;  // jobs 1..255 besides job 0
// Job `n` (0 = job_zero, n-1 of cfg.jobs); n must be < job_count(cfg).
JobConfig job_at(const ServiceConfig& cfg, std::size_t n);
std::size_t job_count(const ServiceConfig& cfg);
// Every setting equal, config_file included (geometry compared field by field).
bool operator==(const ServiceConfig& a, const ServiceConfig& b);

// Parses YAML text; `origin` names the file in messages and becomes
// config_file. Unknown keys, duplicate keys and wrong types are refused; values
// are not range-checked here (validate() does that). Empty text = defaults.
ServiceConfig parse_config_yaml(const std::string& text, const std::string& origin);
// Reads and parses `path` (not validated); ConfigError naming the path when unreadable.
ServiceConfig load_config_file(const std::string& path);
// Interprets a --camera / camera.source string ("sim", "file:PATH", IPv4, device id):
// sets source, kind, address (GigE) and path (files); never throws (validate()
// refuses an empty source, "file:" without a path, a malformed dotted address).
void set_camera_source(CameraConfig& camera, const std::string& source);
// Throws ConfigError naming the first bad key, prefixed with cfg.config_file
// when set: "seamtrack.yaml: geometry.focal_px: must be > 0 (got -3)".
void validate(const ServiceConfig& cfg);
// "HOST:PORT" -> ListenAddress (HOST: IPv4 literal or "localhost", PORT 0..65535,
// 0 = ephemeral); throws ConfigError "KEY: expected HOST:PORT ... (got "...")".
ListenAddress parse_listen(const std::string& text, const std::string& key);

// The command line: --config FILE then the flag overrides. Returns nullopt when
// --help, --version or --print-config was printed on stdout (exit 0). Throws
// ConfigError on a bad flag, file or value. `version` is what --version prints
// ("seamtrackd <version>"): pass SEAMTRACK_VERSION from seamtrackd's main.
std::optional<ServiceConfig> parse_command_line(int argc, const char* const* argv,
                                                std::string_view version = "unknown");

// The same without printing: what the command line asks for and the text to
// print. parse_command_line() is this plus `std::cout << output`.
enum class CommandLineAction : std::uint8_t {
    kRun,          // config: the validated effective configuration
    kHelp,         // output: the --help text
    kVersion,      // output: "seamtrackd <version>\n" (no file read, nothing validated)
    kPrintConfig,  // output: to_yaml(config); config validated as for kRun
};
struct CommandLine {
    CommandLineAction action = CommandLineAction::kRun;
    ServiceConfig config;
    std::string output;
};
CommandLine interpret_command_line(int argc, const char* const* argv,
                                   std::string_view version = "unknown");

// The effective configuration as YAML (for --print-config and the logs).
std::string to_yaml(const ServiceConfig& cfg);
// One top-level section ("geometry") as to_yaml() writes it, for a tool that
// writes that block of a config file (seamtrack calibrate --write).
std::string section_yaml(const ServiceConfig& cfg, std::string_view section);

}  // namespace seamtrack::service
