// seamtrackd's command line: --config FILE first, then the flags override it.
#include <CLI/CLI.hpp>

#include <iostream>
#include <string>

#include "service/config/config_detail.hpp"
#include "service/config/service_config.hpp"

namespace seamtrack::service {

CommandLine interpret_command_line(int argc, const char* const* argv, std::string_view version) {
    CLI::App app{"seamtrackd: seam-tracking vision service (camera -> engine -> Modbus TCP offsets, HTTP metrics)",
                 "seamtrackd"};
    app.set_help_flag("-h,--help", "Print this help and exit");

    std::string config_file, camera, modbus_listen, http_listen, log_level;
    double fps = 0, torch_row = 0, spacing = 0;
    int threads = 0;
    bool print_config = false, show_version = false;

    auto* o_config = app.add_option("--config", config_file,
                                    "YAML configuration file (deploy/seamtrack.yaml documents every key); "
                                    "the flags below override it")
                         ->type_name("FILE");
    auto* o_camera = app.add_option("--camera", camera,
                                    "Frame source: sim (simulated GigE camera), an IPv4 address or an Aravis "
                                    "device id (GigE camera), or file:PATH (dataset/image folder or video)")
                         ->type_name("sim|IP|DEVICE-ID|file:PATH");
    auto* o_modbus = app.add_option("--modbus-listen", modbus_listen, "Modbus TCP server address (modbus.listen)")
                         ->type_name("HOST:PORT");
    auto* o_http = app.add_option("--http-listen", http_listen, "HTTP server address (http.listen)")
                       ->type_name("HOST:PORT");
    auto* o_fps = app.add_option("--fps", fps,
                                 "Frame rate: simulation.frame_rate_hz for sim, camera.frame_rate_hz otherwise")
                      ->type_name("HZ");
    auto* o_log = app.add_option("--log-level", log_level, "trace|debug|info|warn|error|critical|off (log_level)")
                      ->type_name("LEVEL");
    auto* o_torch = app.add_option("--torch-row", torch_row, "Image row of the torch; <0: bottom row (engine.torch_row)")
                        ->type_name("ROW");
    auto* o_spacing = app.add_option("--expected-spacing-mm", spacing,
                                     "Calibration-to-groove spacing prior (engine.expected_spacing_mm)")
                          ->type_name("MM");
    auto* o_threads = app.add_option("--threads", threads, "OpenCV threads for the engine (engine.threads)")
                          ->type_name("N");
    app.add_flag("--print-config", print_config, "Print the effective configuration as YAML and exit");
    app.add_flag("--version", show_version, "Print the version and exit");

    CommandLine result;
    try {
        app.parse(argc, argv);
    } catch (const CLI::CallForHelp&) {
        result.action = CommandLineAction::kHelp;
        result.output = app.help();
        return result;
    } catch (const CLI::CallForAllHelp&) {
        result.action = CommandLineAction::kHelp;
        result.output = app.help("", CLI::AppFormatMode::All);
        return result;
    } catch (const CLI::ParseError& e) {
        throw ConfigError(std::string("command line: ") + e.what() + " (seamtrackd --help lists the flags)");
    }

    if (show_version) {
        result.action = CommandLineAction::kVersion;
        result.output = "seamtrackd " + std::string(version) + "\n";
        return result;
    }

    ServiceConfig cfg;
    if (o_config->count() > 0) cfg = load_config_file(config_file);

    config_detail::FlagOrigins flags;
    if (o_camera->count() > 0) {
        set_camera_source(cfg.camera, camera);
        flags["camera.source"] = "--camera";
    }
    if (o_modbus->count() > 0) {
        cfg.modbus.listen = parse_listen(modbus_listen, "command line: --modbus-listen");
        flags["modbus.listen"] = "--modbus-listen";
    }
    if (o_http->count() > 0) {
        cfg.http.listen = parse_listen(http_listen, "command line: --http-listen");
        flags["http.listen"] = "--http-listen";
    }
    if (o_fps->count() > 0) {
        if (cfg.camera.kind == CameraKind::kSimulated) {
            cfg.simulation.frame_rate_hz = fps;
            flags["simulation.frame_rate_hz"] = "--fps";
        } else {
            cfg.camera.frame_rate_hz = fps;
            flags["camera.frame_rate_hz"] = "--fps";
        }
    }
    if (o_log->count() > 0) {
        cfg.log_level = log_level;
        flags["log_level"] = "--log-level";
    }
    if (o_torch->count() > 0) {
        cfg.engine.torch_row = torch_row;
        flags["engine.torch_row"] = "--torch-row";
    }
    if (o_spacing->count() > 0) {
        cfg.engine.expected_spacing_mm = spacing;
        flags["engine.expected_spacing_mm"] = "--expected-spacing-mm";
    }
    if (o_threads->count() > 0) {
        cfg.engine.threads = threads;
        flags["engine.threads"] = "--threads";
    }
    config_detail::validate_with_origins(cfg, flags);

    result.config = std::move(cfg);
    if (print_config) {
        result.action = CommandLineAction::kPrintConfig;
        result.output = to_yaml(result.config);
    }
    return result;
}

std::optional<ServiceConfig> parse_command_line(int argc, const char* const* argv, std::string_view version) {
    CommandLine cl = interpret_command_line(argc, argv, version);
    if (cl.action != CommandLineAction::kRun) {
        std::cout << cl.output << std::flush;
        return std::nullopt;
    }
    return std::move(cl.config);
}

}  // namespace seamtrack::service
