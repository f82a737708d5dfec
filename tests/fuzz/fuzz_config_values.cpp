// libFuzzer target: the single-value readers of the configuration and the
// seamtrackd command line, with the whole input as the value:
//  - parse_listen(text)    ("HOST:PORT", modbus.listen / http.listen / --*-listen):
//    ListenAddress or ConfigError prefixed with the key; a result has an IPv4 or
//    "localhost" host and to_string() parses back to the same address.
//  - set_camera_source(text) (--camera, camera.source): never throws; kind,
//    address and path follow the documented rules; validate() throws only
//    ConfigError.
//  - the YAML string quoting of to_yaml() (config_detail::quote_value()): any text,
//    quoted, parses back to itself (this is where arbitrary bytes reach it).
//  - interpret_command_line() with the input's lines as arguments, for inputs
//    starting with '-' (others are refused by CLI11 right away; any --config
//    argument is dropped: it would read files). Returns or throws ConfigError;
//    kRun / kPrintConfig configurations validate; --print-config prints exactly
//    to_yaml(), which loads back as the same configuration.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "service/config/config_detail.hpp"
#include "service/config/service_config.hpp"
#include "tests/fuzz/fuzz_support.hpp"

namespace {

using namespace seamtrack::service;

void check_round_trip(const ServiceConfig& cfg, std::string_view input) {
    const std::string yaml = to_yaml(cfg);
    ServiceConfig back;
    try {
        back = parse_config_yaml(yaml, cfg.config_file);
    } catch (const ConfigError& e) {
        fuzz_finding("to_yaml() output does not parse again", e.what(), yaml);
    }
    FUZZ_CHECK(back == cfg, "to_yaml() -> parse_config_yaml() changed the configuration", input, yaml);
}

// to_yaml() writes every string setting through config_detail::quote_value(): the
// value must come back unchanged, in block and in flow context as to_yaml()
// uses them (a small document instead of the whole configuration: fast).
void check_quoting(const std::string& text) {
    const std::string q = config_detail::quote_value(text);
    const std::string yaml = "camera:\n  source: " + q + "\nmodbus:\n  allowed_clients: [" + q + ", " + q + "]\n";
    ServiceConfig back;
    try {
        back = parse_config_yaml(yaml, "");
    } catch (const ConfigError& e) {
        fuzz_finding("a quote_value() string does not parse as YAML", e.what(), yaml);
    }
    FUZZ_CHECK(back.camera.source == text, "quote_value() -> YAML changed the string", text, yaml);
    FUZZ_CHECK(back.modbus.allowed_clients.size() == 2 && back.modbus.allowed_clients[0] == text &&
                   back.modbus.allowed_clients[1] == text,
               "quote_value() -> YAML flow list changed the string", text, yaml);
}

void check_listen(const std::string& text) {
    ListenAddress a;
    try {
        a = parse_listen(text, "fuzz.listen");
    } catch (const ConfigError& e) {
        FUZZ_CHECK(fuzz_starts_with(e.what(), "fuzz.listen: "), "parse_listen() message must name the key", e.what());
        return;
    }
    FUZZ_CHECK(a.host == "localhost" || config_detail::is_ipv4_literal(a.host), "parse_listen() accepted a bad host",
               text);
    ListenAddress b;
    try {
        b = parse_listen(to_string(a), "fuzz.listen");
    } catch (const ConfigError& e) {
        fuzz_finding("to_string(ListenAddress) does not parse again", text, e.what());
    }
    FUZZ_CHECK(a == b, "parse_listen(to_string(a)) != a", text, to_string(a));
}

void check_camera_source(const std::string& text) {
    ServiceConfig cfg;
    set_camera_source(cfg.camera, text);  // documented never to throw: anything escaping is a finding
    const CameraConfig& c = cfg.camera;
    FUZZ_CHECK(c.source == text, "camera.source is not the string given", text);
    if (text == "sim") {
        FUZZ_CHECK(c.kind == CameraKind::kSimulated && c.address.empty() && c.path.empty(), "sim source", text);
    } else if (fuzz_starts_with(text, "file:")) {
        FUZZ_CHECK(c.kind == CameraKind::kFiles && c.path == text.substr(5) && c.address.empty(), "file: source",
                   text);
    } else {
        FUZZ_CHECK(c.kind == CameraKind::kGigE && c.address == text && c.path.empty(), "GigE source", text);
    }
    try {
        validate(cfg);
    } catch (const ConfigError&) {
    }
    check_quoting(text);
}

void check_command_line(std::string_view text) {
    // Without a leading flag CLI11 refuses the first argument at once: skip the
    // (costly) parser setup for those.
    if (text.empty() || text[0] != '-') return;
    std::vector<std::string> args{"seamtrackd"};
    while (!text.empty() && args.size() < 24) {
        const auto nl = text.find('\n');
        std::string arg(text.substr(0, nl));
        text = nl == std::string_view::npos ? std::string_view{} : text.substr(nl + 1);
        if (fuzz_starts_with(arg, "--config")) continue;  // reads a file: not this target's business
        args.push_back(std::move(arg));
    }
    std::vector<const char*> argv;
    for (const auto& a : args) argv.push_back(a.c_str());
    CommandLine cl;
    try {
        cl = interpret_command_line(static_cast<int>(argv.size()), argv.data(), "fuzz");
    } catch (const ConfigError& e) {
        FUZZ_CHECK(e.what()[0] != '\0', "empty command-line error");
        return;
    }
    switch (cl.action) {
        case CommandLineAction::kHelp: FUZZ_CHECK(!cl.output.empty(), "--help printed nothing"); break;
        case CommandLineAction::kVersion: FUZZ_CHECK(cl.output == "seamtrackd fuzz\n", "--version", cl.output); break;
        case CommandLineAction::kPrintConfig:
        case CommandLineAction::kRun:
            FUZZ_CHECK(cl.config.config_file.empty(), "config_file set without --config", cl.config.config_file);
            try {
                validate(cl.config);
            } catch (const ConfigError& e) {
                fuzz_finding("the command line returned a configuration validate() refuses", e.what());
            }
            if (cl.action == CommandLineAction::kPrintConfig) {
                // What --print-config prints loads back as the same configuration.
                FUZZ_CHECK(cl.output == to_yaml(cl.config), "--print-config is not to_yaml()", cl.output);
                check_round_trip(cl.config, args.size() > 1 ? args[1] : std::string());
            }
            break;
    }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const std::string text(reinterpret_cast<const char*>(data), size);
    check_listen(text);
    check_camera_source(text);
    check_command_line(text);
    return 0;
}
