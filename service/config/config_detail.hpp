// Internals shared by the configuration sources (YAML, validation, command line).
#pragma once

#include <map>
#include <string>
#include <string_view>

#include "service/config/service_config.hpp"

namespace seamtrack::service::config_detail {

// A value as it appears in messages: strings quoted, numbers shortest round-trip.
std::string quoted(std::string_view text);
std::string format_number(double value);

bool is_ipv4_literal(std::string_view text);
// Looks like an attempt at a dotted IPv4 address (digits and dots only, with a dot).
bool looks_dotted_numeric(std::string_view text);

// Key path ("engine.torch_row") -> the flag that set it ("--torch-row"), for
// messages about values that came from the command line.
using FlagOrigins = std::map<std::string, std::string>;
void validate_with_origins(const ServiceConfig& cfg, const FlagOrigins& flags);

// Levenshtein distance, for "did you mean".
std::size_t edit_distance(std::string_view a, std::string_view b);

}  // namespace seamtrack::service::config_detail
