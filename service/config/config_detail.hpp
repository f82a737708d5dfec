// Internals shared by the configuration sources (YAML, validation, command line).
#pragma once

#include <map>
#include <string>
#include <string_view>

#include "service/config/service_config.hpp"

namespace seamtrack::service::config_detail {

// A value as it appears in messages: strings quoted, numbers shortest round-trip.
std::string quote_value(std::string_view text);
std::string format_number(double value);

bool is_ipv4_literal(std::string_view text);
// Looks like an attempt at a dotted IPv4 address (digits and dots only, with a dot).
bool looks_dotted_numeric(std::string_view text);

// Key path ("engine.torch_row") -> the flag that set it ("--torch-row"), for
// messages about values that came from the command line.
using FlagOrigins = std::map<std::string, std::string>;
void validate_with_origins(const ServiceConfig& cfg, const FlagOrigins& flags);

// validate()'s reporter: throws ConfigError "FILE: key: what (got VALUE)", or
// "command line: --flag (key): ..." when a flag set the key.
class Checker {
public:
    Checker(const ServiceConfig& cfg, const FlagOrigins& flags) : cfg_(cfg), flags_(flags) {}

    [[noreturn]] void fail(const std::string& key, const std::string& what, const std::string& got) const;
    void require(bool ok, const std::string& key, const std::string& what, double got) const {
        if (!ok) fail(key, what, config_detail::format_number(got));
    }
    void require(bool ok, const std::string& key, const std::string& what, const std::string& got) const {
        if (!ok) fail(key, what, config_detail::quote_value(got));
    }
    void int_range(long long v, long long lo, long long hi, const std::string& key) const {
        if (v < lo || v > hi) fail(key, "must be " + std::to_string(lo) + ".." + std::to_string(hi), std::to_string(v));
    }

private:
    const ServiceConfig& cfg_;
    const FlagOrigins& flags_;
};

// Levenshtein distance, for "did you mean".
std::size_t edit_distance(std::string_view a, std::string_view b);

}  // namespace seamtrack::service::config_detail
