// libFuzzer target: the seamtrackd configuration file (YAML), as --config reads it.
//
// Checks, for any input text:
//  - parse_config_yaml() either returns a configuration or throws ConfigError
//    whose message starts with the file name; nothing else may escape (any
//    other exception terminates = a finding). config_file is the origin.
//  - validate() either passes or throws ConfigError prefixed "fuzz.yaml: ".
//  - a valid configuration's addresses are what protocol::Server and the
//    simulated camera accept (inet_pton), "localhost" listen hosts aside.
//  - to_yaml() of whatever parsed (valid or not) parses again, compares equal,
//    validates the same way (same message) and prints the same text again.
#include <arpa/inet.h>

#include <cstddef>
#include <cstdint>
#include <string>

#include "service/config/service_config.hpp"
#include "tests/fuzz/fuzz_support.hpp"

namespace {

constexpr const char* kOrigin = "fuzz.yaml";

// "" when valid, else the ConfigError message.
std::string validation_error(const seamtrack::service::ServiceConfig& cfg) {
    try {
        seamtrack::service::validate(cfg);
    } catch (const seamtrack::service::ConfigError& e) {
        const std::string msg = e.what();
        FUZZ_CHECK(fuzz_starts_with(msg, std::string(kOrigin) + ": "), "validate() message must name the file", msg);
        FUZZ_CHECK(msg.size() > 11, "validate() message is empty", msg);
        return msg;
    }
    return {};
}

bool inet_ok(const std::string& host) {
    in_addr a{};
    return ::inet_pton(AF_INET, host.c_str(), &a) == 1;
}

void check_addresses(const seamtrack::service::ServiceConfig& cfg) {
    for (const auto* l : {&cfg.modbus.listen, &cfg.http.listen})
        FUZZ_CHECK(l->host == "localhost" || inet_ok(l->host), "valid listen host refused by inet_pton", l->host);
    for (const auto& c : cfg.modbus.allowed_clients)
        FUZZ_CHECK(inet_ok(c), "valid modbus.allowed_clients entry refused by inet_pton", c);
    FUZZ_CHECK(inet_ok(cfg.simulation.interface_address), "valid simulation.interface_address refused by inet_pton",
               cfg.simulation.interface_address);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    using namespace seamtrack::service;
    const std::string text(reinterpret_cast<const char*>(data), size);

    ServiceConfig cfg;
    try {
        cfg = parse_config_yaml(text, kOrigin);
    } catch (const ConfigError& e) {
        const std::string msg = e.what();
        FUZZ_CHECK(fuzz_starts_with(msg, kOrigin), "parse error message must name the file", msg);
        return 0;
    }
    FUZZ_CHECK(cfg.config_file == kOrigin, "config_file is not the origin", cfg.config_file);
    const std::string error = validation_error(cfg);
    if (error.empty()) check_addresses(cfg);

    // Round trip through the emitter (--print-config, the logs).
    const std::string yaml = to_yaml(cfg);
    ServiceConfig back;
    try {
        back = parse_config_yaml(yaml, kOrigin);
    } catch (const ConfigError& e) {
        fuzz_finding("to_yaml() output does not parse again", e.what(), yaml);
    }
    FUZZ_CHECK(back == cfg, "to_yaml() -> parse_config_yaml() changed the configuration", text, yaml);
    FUZZ_CHECK(validation_error(back) == error, "the round trip changed the validation result", error, yaml);
    FUZZ_CHECK(to_yaml(back) == yaml, "to_yaml() is not stable over a round trip", yaml);
    return 0;
}
