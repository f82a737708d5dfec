#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <string>
#include <vector>

#include "service/config/service_config.hpp"

namespace {

using seamtrack::service::CameraKind;
using seamtrack::service::CommandLineAction;
using seamtrack::service::ConfigError;
using seamtrack::service::ServiceConfig;
namespace svc = seamtrack::service;

// Named, not defaults() temporaries (GCC 12 warns falsely about those).
const ServiceConfig& defaults() {
    static const ServiceConfig cfg;
    return cfg;
}

const std::string kDeployYaml = std::string(SEAMTRACK_SOURCE_DIR) + "/deploy/seamtrack.yaml";

// The ConfigError message of parse + validate, "" when none.
std::string error_of(const std::string& yaml) {
    try {
        svc::validate(svc::parse_config_yaml(yaml, "seamtrack.yaml"));
    } catch (const ConfigError& e) {
        return e.what();
    }
    return "";
}

// A YAML text and a piece of the error it must give.
struct ErrorCase {
    const char* yaml;
    const char* expected;
};

void expect_errors(std::initializer_list<ErrorCase> cases) {
    for (const auto& c : cases) {
        const std::string err = error_of(c.yaml);
        EXPECT_NE(err.find(c.expected), std::string::npos) << "yaml: " << c.yaml << "\nerror: " << err;
    }
}

svc::CommandLine run_cli(std::vector<std::string> args) {
    args.insert(args.begin(), "seamtrackd");
    std::vector<const char*> argv;
    for (const auto& a : args) argv.push_back(a.c_str());
    return svc::interpret_command_line(static_cast<int>(argv.size()), argv.data(), "1.2.3");
}

std::string cli_error(std::vector<std::string> args) {
    try {
        run_cli(std::move(args));
    } catch (const ConfigError& e) {
        return e.what();
    }
    return "";
}

class TempFile {
public:
    explicit TempFile(const std::string& text) {
        path_ = (std::filesystem::temp_directory_path() /
                 ("seamtrack-config-test-" + std::to_string(::getpid()) + "-" + std::to_string(counter_++) + ".yaml"))
                    .string();
        std::ofstream(path_) << text;
    }
    ~TempFile() { std::filesystem::remove(path_); }
    const std::string& path() const { return path_; }

private:
    static inline int counter_ = 0;
    std::string path_;
};

TEST(ConfigDefaults, AreValid) {
    const ServiceConfig cfg;
    EXPECT_NO_THROW(svc::validate(cfg));
    EXPECT_EQ(cfg.camera.kind, CameraKind::kSimulated);
    EXPECT_EQ(cfg.modbus.listen.port, 1502);
    EXPECT_EQ(cfg.http.listen.port, 8080);
}

TEST(ConfigDefaults, EqualTheDocumentedDeployFile) {
    ServiceConfig file = svc::load_config_file(kDeployYaml);
    EXPECT_EQ(file.config_file, kDeployYaml);
    EXPECT_NO_THROW(svc::validate(file));
    file.config_file.clear();
    EXPECT_TRUE(file == defaults()) << svc::to_yaml(file);
}

TEST(ConfigYaml, EmptyFileGivesDefaults) {
    ServiceConfig cfg = svc::parse_config_yaml("", "empty.yaml");
    EXPECT_EQ(cfg.config_file, "empty.yaml");
    cfg.config_file.clear();
    EXPECT_TRUE(cfg == defaults());
    cfg = svc::parse_config_yaml("# only a comment\n", "c.yaml");
    cfg.config_file.clear();
    EXPECT_TRUE(cfg == defaults());
    cfg = svc::parse_config_yaml("camera:\nengine:\n", "c.yaml");  // empty sections
    cfg.config_file.clear();
    EXPECT_TRUE(cfg == defaults());
}

TEST(ConfigYaml, ReadsEveryKind) {
    const ServiceConfig cfg = svc::parse_config_yaml(R"(
camera: {source: "file:/data/run1", exposure_us: 1200, roi: {x: 8, y: 4, width: 768, height: 576}, loop: false,
         frame_timeout_ms: 900}
simulation: {groove: bevel, seed: 18446744073709551615, flame: 0.25}
geometry: {focal_px: 1650.5, width: 768}
engine: {torch_row: 500, threads: 2}
modbus: {listen: "0.0.0.0:502", allowed_clients: [10.0.0.5, 10.0.0.6], float_word_order: cdab, max_connections: 4}
http: {listen: "localhost:9000", snapshot_quality: 60}
log_level: debug
)",
                                                     "x.yaml");
    EXPECT_EQ(cfg.camera.kind, CameraKind::kFiles);
    EXPECT_EQ(cfg.camera.path, "/data/run1");
    EXPECT_EQ(cfg.camera.exposure_us, 1200);
    EXPECT_EQ(cfg.camera.roi_x, 8);
    EXPECT_EQ(cfg.camera.roi_height, 576);
    EXPECT_FALSE(cfg.camera.loop);
    EXPECT_EQ(cfg.camera.frame_timeout.count(), 900);
    EXPECT_EQ(cfg.simulation.groove, seamtrack::vision::GrooveStyle::kBevel);
    EXPECT_EQ(cfg.simulation.seed, 18446744073709551615ULL);
    EXPECT_EQ(cfg.simulation.flame, 0.25);
    EXPECT_EQ(cfg.geometry.focal_px, 1650.5);
    EXPECT_EQ(cfg.engine.torch_row, 500);
    EXPECT_EQ(cfg.engine.threads, 2);
    EXPECT_EQ(cfg.modbus.listen.host, "0.0.0.0");
    EXPECT_EQ(cfg.modbus.listen.port, 502);
    EXPECT_EQ(cfg.modbus.allowed_clients, (std::vector<std::string>{"10.0.0.5", "10.0.0.6"}));
    EXPECT_EQ(cfg.modbus.float_word_order, "cdab");
    EXPECT_EQ(cfg.modbus.max_connections, 4u);
    EXPECT_EQ(cfg.http.listen.host, "localhost");
    EXPECT_EQ(cfg.http.listen.port, 9000);
    EXPECT_EQ(cfg.http.snapshot_quality, 60);
    EXPECT_EQ(cfg.log_level, "debug");
    EXPECT_NO_THROW(svc::validate(cfg));
}

TEST(ConfigValidate, RangeErrorsNameFileKeyAndValue) {
    expect_errors({
        {"geometry: {focal_px: -3}", "seamtrack.yaml: geometry.focal_px: must be > 0 (got -3)"},
        {"geometry: {width: 8}", "geometry.width: must be 16..8192 (got 8)"},
        {"geometry: {focal_px: 100, pitch_deg: 50}", "seamtrack.yaml: geometry: horizon inside the image"},
        {"engine: {torch_row: 576}", "engine.torch_row: must be negative (bottom row) or < geometry.height = 576 (got 576)"},
        {"engine: {expected_spacing_mm: 0}", "engine.expected_spacing_mm: must be > 0 (got 0)"},
        {"engine: {spacing_sigma_rel: 1.5}", "engine.spacing_sigma_rel: must be in (0, 1] (got 1.5)"},
        {"engine: {threads: 0}", "engine.threads: must be 1..64 (got 0)"},
        {"camera: {frame_rate_hz: 0}", "camera.frame_rate_hz: must be in (0, 1000] or -1"},
        {"camera: {frame_rate_hz: -2}", "camera.frame_rate_hz:"},
        {"simulation: {frame_rate_hz: 2000}", "simulation.frame_rate_hz: must be in (0, 1000] (got 2000)"},
        {"camera: {buffers: 1}", "camera.buffers: must be 2..64 (got 1)"},
        {"camera: {roi: {x: -1}}", "camera.roi.x: must be 0..8191 (got -1)"},
        {"camera: {roi: {width: 640, height: 480}}", "camera.roi.width: must equal geometry.width = 768"},
        {"camera: {roi: {width: 768}}", "camera.roi.height: roi.width and roi.height are both 0"},
        {"camera: {frame_timeout_ms: 0}", "camera.frame_timeout_ms: must be 1..600000 ms (got 0)"},
        {"camera: {reconnect_initial_ms: 5000}", "camera.reconnect_initial_ms: must be <= camera.reconnect_max_ms = 4000 (got 5000)"},
        {"camera: {source: \"file:\"}", "camera.source: file: needs a path"},
        {"camera: {source: \"192.168.1.300\"}", "camera.source: not a valid IPv4 address (got \"192.168.1.300\")"},
        {"camera: {source: \"\"}", "camera.source: must be sim, file:PATH"},
        {"modbus: {stale_limit_ms: 5}", "modbus.stale_limit_ms: must be 10..10000 ms (got 5)"},
        {"modbus: {max_connections: 0}", "modbus.max_connections: must be 1..1024 (got 0)"},
        {"modbus: {max_connections: -1}", "modbus.max_connections: must be 1..1024 (got \"-1\")"},
        {"modbus: {float_word_order: abdc}", "modbus.float_word_order: must be abcd or cdab (got \"abdc\")"},
        {"modbus: {allowed_clients: [10.0.0.1, plc.local]}", "modbus.allowed_clients[1]: must be an IPv4 address (got \"plc.local\")"},
        {"http: {snapshot_quality: 0}", "http.snapshot_quality: must be 1..100 (got 0)"},
        {"http: {max_connections: 2000}", "http.max_connections: must be 1..1024 (got 2000)"},
        {"http: {listen: \"127.0.0.1:1502\"}", "http.listen: must differ from modbus.listen = \"127.0.0.1:1502\""},
        {"http: {listen: \"0.0.0.0:1502\"}", "http.listen: must differ from modbus.listen"},
        {"log_level: verbose", "log_level: must be one of trace, debug, info, warn, error, critical, off (got \"verbose\")"},
        {"simulation: {ring_frames: 0}", "simulation.ring_frames: must be 1..1000 (got 0)"},
        {"simulation: {wobble_mm: -0.5}", "simulation.wobble_mm: must be >= 0 (got -0.5)"},
        {"simulation: {rust: 1.5}", "simulation.rust: must be in [0, 1] (got 1.5)"},
        {"simulation: {flame: -0.1}", "simulation.flame: must be in [0, 1] (got -0.1)"},
        {"simulation: {interface_address: localhost}", "simulation.interface_address: must be an IPv4 address"},
    });
}

TEST(ConfigYaml, UnquotedListenAndNoOrigin) {
    const ServiceConfig cfg = svc::parse_config_yaml("modbus:\n  listen: 192.168.1.10:502\n", "");
    EXPECT_EQ(cfg.modbus.listen, (svc::ListenAddress{"192.168.1.10", 502}));
    EXPECT_EQ(cfg.config_file, "");
    try {
        svc::parse_config_yaml("engine: {threads: many}", "");
        FAIL() << "no error";
    } catch (const ConfigError& e) {
        EXPECT_EQ(std::string(e.what()), "configuration:1: engine.threads: expected an integer (got \"many\")");
    }
}

TEST(ConfigValidate, EphemeralPortsAllowedAndNotAConflict) {
    EXPECT_EQ(error_of("modbus: {listen: \"127.0.0.1:0\"}\nhttp: {listen: \"127.0.0.1:0\"}"), "");
}

TEST(ConfigYaml, UnknownKeysAreRefusedWithASuggestion) {
    EXPECT_NE(error_of("camra: {source: sim}").find("seamtrack.yaml:1: unknown key \"camra\" (did you mean \"camera\"?)"),
              std::string::npos)
        << error_of("camra: {source: sim}");
    const std::string nested = error_of("camera:\n  source: sim\n  exposure: 100\n");
    EXPECT_NE(nested.find("seamtrack.yaml:3: camera: unknown key \"exposure\" (did you mean \"exposure_us\"?)"),
              std::string::npos)
        << nested;
    const std::string deep = error_of("camera: {roi: {left: 3}}");
    EXPECT_NE(deep.find("camera.roi: unknown key \"left\""), std::string::npos) << deep;
    const std::string far = error_of("zzzzzzzz: 1");
    EXPECT_NE(far.find("unknown key \"zzzzzzzz\" (known: camera, simulation"), std::string::npos) << far;
}

TEST(ConfigYaml, DuplicateKeysAreRefused) {
    const std::string err = error_of("engine:\n  threads: 2\n  threads: 3\n");
    EXPECT_NE(err.find("engine: duplicate key \"threads\""), std::string::npos) << err;
}

TEST(ConfigYaml, WrongTypesNameTheKey) {
    expect_errors({
        {"geometry:\n  focal_px: abc\n", "seamtrack.yaml:2: geometry.focal_px: expected a number (got \"abc\")"},
        {"geometry: {focal_px: \"1700\"}", "geometry.focal_px: expected a number (got \"1700\")"},
        {"geometry: {width: 768.5}", "geometry.width: expected an integer (got \"768.5\")"},
        {"camera: {buffers: [1, 2]}", "camera.buffers: expected an integer (got a list)"},
        {"camera: {loop: maybe}", "camera.loop: expected true or false (got \"maybe\")"},
        {"camera: {gain: }", "camera.gain: expected a number (got nothing)"},
        {"camera: sim", "camera: expected a map of keys (got \"sim\")"},
        {"simulation: {groove: vee}", "simulation.groove: expected engraved or bevel (got \"vee\")"},
        {"simulation: {seed: -1}", "simulation.seed: expected an integer 0..18446744073709551615 (got \"-1\")"},
        {"simulation: {serial: {a: 1}}", "simulation.serial: expected a string (got a map)"},
        {"modbus: {allowed_clients: 10.0.0.1}", "modbus.allowed_clients: expected a list of strings (got \"10.0.0.1\")"},
        {"engine: {stall_limit_ms: 1.5}", "engine.stall_limit_ms: expected an integer (got \"1.5\")"},
        {"geometry: {focal_px: .inf}", "geometry.focal_px: expected a number (got \".inf\")"},
        {"- a\n- b\n", "the top level: expected a map of keys (got a list)"},
    });
}

TEST(ConfigYaml, SyntaxErrorGivesTheLine) {
    const std::string err = error_of("camera:\n  source: sim\n  buffers: [8\nengine: {}\n");
    EXPECT_NE(err.find("seamtrack.yaml:"), std::string::npos) << err;
    EXPECT_NE(err.find("YAML syntax error"), std::string::npos) << err;
    const std::string err2 = error_of("camera:\n  source: sim\n bad indentation: 1\n");
    EXPECT_NE(err2.find("seamtrack.yaml:3:"), std::string::npos) << err2;
}

TEST(ConfigYaml, MissingFileNamesThePath) {
    try {
        svc::load_config_file("/nonexistent/dir/seamtrack.yaml");
        FAIL() << "no error";
    } catch (const ConfigError& e) {
        EXPECT_NE(std::string(e.what()).find("/nonexistent/dir/seamtrack.yaml: cannot read"), std::string::npos)
            << e.what();
    }
}

TEST(ConfigYaml, RoundTripsThroughToYaml) {
    ServiceConfig c;
    c.config_file = "round.yaml";
    svc::set_camera_source(c.camera, "Basler-12345");
    c.camera.exposure_us = 1234.5678;
    c.camera.gain = 0.1;
    c.camera.roi_x = 16;
    c.camera.roi_width = 640;
    c.camera.roi_height = 480;
    c.geometry.width = 640;
    c.geometry.height = 480;
    c.geometry.cx = 319.5;
    c.geometry.cy = 1.0 / 3.0;
    c.camera.loop = false;
    c.camera.reconnect_max = std::chrono::milliseconds(9000);
    c.simulation.serial = "odd \"serial\" \\ name";
    c.simulation.groove = seamtrack::vision::GrooveStyle::kBevel;
    c.simulation.seed = 18446744073709551615ULL;
    c.simulation.heading_deg = -2.0e-7;
    c.engine.torch_row = 479;
    c.engine.seed = 42;
    c.modbus.listen = {"0.0.0.0", 502};
    c.modbus.allowed_clients = {"10.1.2.3", "10.1.2.4"};
    c.modbus.float_word_order = "cdab";
    c.http.listen = {"localhost", 0};
    c.http.max_request_bytes = 65536;
    c.log_level = "warn";
    ASSERT_NO_THROW(svc::validate(c));
    const std::string yaml = svc::to_yaml(c);
    const ServiceConfig back = svc::parse_config_yaml(yaml, "round.yaml");
    EXPECT_TRUE(back == c) << yaml << "\n---\n" << svc::to_yaml(back);
    EXPECT_EQ(back.camera.kind, CameraKind::kGigE);
    EXPECT_EQ(back.geometry.cy, 1.0 / 3.0);

    ServiceConfig d;
    const ServiceConfig d_back = svc::parse_config_yaml(svc::to_yaml(d), "");
    EXPECT_TRUE(d_back == d);
    // And the comparison notices a difference.
    ServiceConfig e = d;
    e.geometry.focal_px += 1;
    EXPECT_FALSE(e == d);
}

TEST(ConfigListen, ParsesAndRefuses) {
    const auto a = svc::parse_listen("192.168.0.10:502", "modbus.listen");
    EXPECT_EQ(a.host, "192.168.0.10");
    EXPECT_EQ(a.port, 502);
    EXPECT_EQ(svc::parse_listen("localhost:0", "k").port, 0);
    EXPECT_EQ(svc::to_string(a), "192.168.0.10:502");
    for (const char* bad : {"localhost:99999", "127.0.0.1", ":80", "127.0.0.1:", "127.0.0.1:http", "plc.local:502",
                            "256.1.1.1:80", "127.0.0.1:-1", "127.0.0.1:80:90", "[::1]:80", ""}) {
        try {
            svc::parse_listen(bad, "modbus.listen");
            ADD_FAILURE() << "accepted " << bad;
        } catch (const ConfigError& e) {
            const std::string msg = e.what();
            EXPECT_NE(msg.find("modbus.listen: expected HOST:PORT"), std::string::npos) << msg;
            EXPECT_NE(msg.find(std::string("(got \"") + bad + "\")"), std::string::npos) << msg;
        }
    }
    const std::string err = error_of("modbus: {listen: \"localhost:99999\"}");
    EXPECT_NE(err.find("seamtrack.yaml:1: modbus.listen: expected HOST:PORT"), std::string::npos) << err;
    EXPECT_NE(err.find("port 1..65535"), std::string::npos) << err;
    EXPECT_NE(err.find("(got \"localhost:99999\")"), std::string::npos) << err;
}

TEST(ConfigCamera, SourceVariants) {
    svc::CameraConfig c;
    svc::set_camera_source(c, "sim");
    EXPECT_EQ(c.kind, CameraKind::kSimulated);
    svc::set_camera_source(c, "192.168.1.20");
    EXPECT_EQ(c.kind, CameraKind::kGigE);
    EXPECT_EQ(c.address, "192.168.1.20");
    EXPECT_EQ(c.source, "192.168.1.20");
    svc::set_camera_source(c, "Basler-12345");
    EXPECT_EQ(c.kind, CameraKind::kGigE);
    EXPECT_EQ(c.address, "Basler-12345");
    svc::set_camera_source(c, "file:/tmp/x");
    EXPECT_EQ(c.kind, CameraKind::kFiles);
    EXPECT_EQ(c.path, "/tmp/x");
    EXPECT_EQ(c.address, "");
    svc::set_camera_source(c, "sim");
    EXPECT_EQ(c.path, "");
}

TEST(ConfigCommandLine, CameraVariants) {
    EXPECT_EQ(run_cli({"--camera", "sim"}).config.camera.kind, CameraKind::kSimulated);
    const auto ip = run_cli({"--camera", "192.168.1.20"}).config.camera;
    EXPECT_EQ(ip.kind, CameraKind::kGigE);
    EXPECT_EQ(ip.address, "192.168.1.20");
    const auto id = run_cli({"--camera=Basler-12345"}).config.camera;
    EXPECT_EQ(id.kind, CameraKind::kGigE);
    EXPECT_EQ(id.address, "Basler-12345");
    const auto file = run_cli({"--camera", "file:/tmp/x"}).config.camera;
    EXPECT_EQ(file.kind, CameraKind::kFiles);
    EXPECT_EQ(file.path, "/tmp/x");
    const std::string err = cli_error({"--camera", "file:"});
    EXPECT_NE(err.find("command line: --camera (camera.source): file: needs a path"), std::string::npos) << err;
}

TEST(ConfigCommandLine, FlagsOverrideTheFile) {
    const TempFile file(R"(
camera: {source: "192.168.1.20", frame_rate_hz: 25}
simulation: {frame_rate_hz: 30}
modbus: {listen: "127.0.0.1:1600"}
http: {listen: "127.0.0.1:8100"}
engine: {torch_row: 100, expected_spacing_mm: 30, threads: 2}
log_level: warn
)");
    const auto from_file = run_cli({"--config", file.path()});
    EXPECT_EQ(from_file.action, CommandLineAction::kRun);
    EXPECT_EQ(from_file.config.config_file, file.path());
    EXPECT_EQ(from_file.config.modbus.listen.port, 1600);
    EXPECT_EQ(from_file.config.engine.torch_row, 100);

    const auto cl = run_cli({"--config", file.path(), "--modbus-listen", "0.0.0.0:502", "--http-listen",
                             "127.0.0.1:8081", "--fps", "40", "--log-level", "debug", "--torch-row", "400",
                             "--expected-spacing-mm", "36.5", "--threads", "3"});
    const ServiceConfig& c = cl.config;
    EXPECT_EQ(c.modbus.listen, (svc::ListenAddress{"0.0.0.0", 502}));
    EXPECT_EQ(c.http.listen, (svc::ListenAddress{"127.0.0.1", 8081}));
    EXPECT_EQ(c.camera.frame_rate_hz, 40);       // a GigE camera: --fps is the camera's rate
    EXPECT_EQ(c.simulation.frame_rate_hz, 30);
    EXPECT_EQ(c.log_level, "debug");
    EXPECT_EQ(c.engine.torch_row, 400);
    EXPECT_EQ(c.engine.expected_spacing_mm, 36.5);
    EXPECT_EQ(c.engine.threads, 3);
    EXPECT_EQ(c.camera.address, "192.168.1.20");  // from the file, not overridden

    // --camera sim: --fps goes to the simulation.
    const auto sim = run_cli({"--fps", "12", "--camera", "sim", "--config", file.path()}).config;
    EXPECT_EQ(sim.camera.kind, CameraKind::kSimulated);
    EXPECT_EQ(sim.simulation.frame_rate_hz, 12);
    EXPECT_EQ(sim.camera.frame_rate_hz, 25);
}

TEST(ConfigCommandLine, ErrorsNameTheFlag) {
    std::string err = cli_error({"--modbus-listen", "localhost:99999"});
    EXPECT_NE(err.find("--modbus-listen: expected HOST:PORT"), std::string::npos) << err;
    EXPECT_NE(err.find("(got \"localhost:99999\")"), std::string::npos) << err;
    err = cli_error({"--http-listen", "8080"});
    EXPECT_NE(err.find("--http-listen: expected HOST:PORT"), std::string::npos) << err;
    err = cli_error({"--http-listen", "127.0.0.1:1502"});
    EXPECT_NE(err.find("--http-listen (http.listen): must differ from modbus.listen"), std::string::npos) << err;
    err = cli_error({"--torch-row", "600"});
    EXPECT_NE(err.find("command line: --torch-row (engine.torch_row): must be negative (bottom row) or < geometry.height = 576 (got 600)"),
              std::string::npos)
        << err;
    err = cli_error({"--threads", "0"});
    EXPECT_NE(err.find("--threads (engine.threads): must be 1..64 (got 0)"), std::string::npos) << err;
    err = cli_error({"--log-level", "loud"});
    EXPECT_NE(err.find("--log-level (log_level)"), std::string::npos) << err;
    err = cli_error({"--fps", "fast"});
    EXPECT_NE(err.find("command line: "), std::string::npos) << err;
    EXPECT_NE(err.find("--fps"), std::string::npos) << err;
    err = cli_error({"--no-such-flag"});
    EXPECT_NE(err.find("--no-such-flag"), std::string::npos) << err;
    err = cli_error({"--config"});
    EXPECT_NE(err.find("--config"), std::string::npos) << err;
    err = cli_error({"--config", "/nonexistent/seamtrack.yaml"});
    EXPECT_NE(err.find("/nonexistent/seamtrack.yaml: cannot read"), std::string::npos) << err;
    // A range error in the file (not overridden) names the file.
    const TempFile file("geometry: {focal_px: -3}\n");
    err = cli_error({"--config", file.path(), "--threads", "2"});
    EXPECT_NE(err.find(file.path() + ": geometry.focal_px: must be > 0 (got -3)"), std::string::npos) << err;
}

TEST(ConfigCommandLine, HelpVersionAndPrintConfig) {
    const auto help = run_cli({"--help"});
    EXPECT_EQ(help.action, CommandLineAction::kHelp);
    for (const char* flag : {"--config", "--camera", "--modbus-listen", "--http-listen", "--fps", "--log-level",
                             "--torch-row", "--expected-spacing-mm", "--threads", "--print-config", "--version"}) {
        EXPECT_NE(help.output.find(flag), std::string::npos) << flag;
    }
    const auto version = run_cli({"--version", "--config", "/nonexistent.yaml"});  // no file read
    EXPECT_EQ(version.action, CommandLineAction::kVersion);
    EXPECT_EQ(version.output, "seamtrackd 1.2.3\n");

    const auto print = run_cli({"--print-config", "--threads", "4"});
    EXPECT_EQ(print.action, CommandLineAction::kPrintConfig);
    EXPECT_EQ(print.output, svc::to_yaml(print.config));
    EXPECT_NE(print.output.find("  threads: 4\n"), std::string::npos) << print.output;
    EXPECT_TRUE(svc::parse_config_yaml(print.output, "") == print.config);

    const auto none = run_cli({});
    EXPECT_EQ(none.action, CommandLineAction::kRun);
    EXPECT_TRUE(none.config == defaults());

    // parse_command_line prints and returns nullopt for the three.
    const char* argv[] = {"seamtrackd", "--version"};
    testing::internal::CaptureStdout();
    const auto r = svc::parse_command_line(2, argv, "9.9");
    const std::string out = testing::internal::GetCapturedStdout();
    EXPECT_FALSE(r.has_value());
    EXPECT_EQ(out, "seamtrackd 9.9\n");
    const char* argv2[] = {"seamtrackd", "--threads", "2"};
    const auto r2 = svc::parse_command_line(3, argv2);
    ASSERT_TRUE(r2.has_value());
    EXPECT_EQ(r2->engine.threads, 2);
}

}  // namespace
