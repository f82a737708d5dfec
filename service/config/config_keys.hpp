// The configuration keys, one row each (config_keys.cpp): the YAML path, the
// member of ServiceConfig it sets, its range, whether a reload (SIGHUP) applies
// it, the command-line flag that overrides it and a comment. The default is the
// member's initial value in ServiceConfig. Everything that lists keys works from
// this table: parse_config_yaml() (which keys exist, in which section, their
// types), validate() (the ranges; rules that involve several keys are attached
// to the key or section they end with), to_yaml(), the command-line flags, and
// the reload diff (config_values()). deploy/seamtrack.yaml documents the same
// keys with the same defaults (tests/unit/config_keys_test.cpp checks it).
#pragma once

#include <chrono>
#include <cstdint>
#include <limits>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <variant>
#include <vector>

#include "service/config/service_config.hpp"

namespace seamtrack::service {

namespace config_detail {
class Checker;
}

// Where a key's value lives, typed. size_t and uint64_t are one type here, so
// the integer kinds that are read differently are wrapped.
struct SeedRef {
    std::uint64_t* value;  // any integer 0..2^64-1
};
struct CountRef {
    std::size_t* value;  // a count >= 0 (negative refused while parsing, with the range)
};
struct CameraSourceRef {
    CameraConfig* camera;  // camera.source: set_camera_source() sets kind, address and path too
};
using ValueRef = std::variant<double*, int*, SeedRef, CountRef, std::chrono::milliseconds*, bool*, std::string*,
                              std::vector<std::string>*, ListenAddress*, CameraSourceRef, vision::GrooveStyle*,
                              LineOrder*, JobGroove*>;

// The values validate() accepts for a number: lo..hi (open or closed ends,
// infinite = unbounded; always finite), or exactly `also`. Integer kinds are
// refused with "must be LO..HI" (" ms" for milliseconds), real ones with `what`.
struct ValueRange {
    bool checked = false;
    double lo = -std::numeric_limits<double>::infinity();
    double hi = std::numeric_limits<double>::infinity();
    bool lo_open = false, hi_open = false;
    std::optional<double> also;  // allowed besides the range (-1: leave the camera's value, 0: off)
    std::string_view what;       // the message for a real number outside ("must be > 0")
};

struct ConfigKey {
    std::string_view path;               // "camera.roi.x": section(s) and key, as in YAML
    ValueRef (*member)(ServiceConfig&);  // the setting
    ValueRange range = {};               // checked by validate()
    // Rules beyond the range, run right after it (nullptr: none). They may look
    // at other keys ("engine.torch_row" < geometry.height).
    void (*check)(const config_detail::Checker&, const ServiceConfig&) = nullptr;
    bool reloadable = false;             // applied by a reload (SIGHUP); the others need a restart
    // The command-line flag that overrides the key ("" = none). One flag may set
    // either of two keys: `flag_applies` picks (nullptr: always this key).
    std::string_view flag = {};
    std::string_view flag_value = {};    // its value's name in --help ("HOST:PORT")
    std::string_view flag_help = {};     // the --help line ("" on the second key of a shared flag)
    int flag_position = 0;               // where --help lists it (after --config)
    bool (*flag_applies)(const ServiceConfig&) = nullptr;
    std::string_view comment = {};       // what it is (deploy/seamtrack.yaml says more)
};

// A list of records: `jobs:` is a YAML list whose items are maps with the keys
// of job_keys(), read, range-checked and written by the same code as the keys
// above (the record's path in messages is "jobs[2].torch_row"). A record starts
// as job_zero() of the configuration read so far, so a key it leaves out is the
// top-level value. The list as a whole is one setting for the reload diff
// (restart needed) and one line `jobs:` in deploy/seamtrack.yaml.
struct JobKey {
    std::string_view name;              // "expected_spacing_mm"
    ValueRef (*member)(JobConfig&);
    ValueRange range = {};
    // Rules beyond the range (the job's path prefix, "jobs[2]", given); nullptr: none.
    void (*check)(const config_detail::Checker&, const ServiceConfig&, const JobConfig&, const std::string&) = nullptr;
    std::string_view comment = {};
};
std::span<const JobKey> job_keys();
// The value of a job's key as to_yaml() writes it.
std::string job_value_text(const JobKey& key, const JobConfig& job);
// The text of any value as to_yaml() writes it.
std::string value_text(const ValueRef& ref);
// The whole jobs list as one flow-style YAML value ("[]" or "[{name: ..., ...}, ...]").
std::string jobs_text(const ServiceConfig& cfg);

// Every key, in the order of to_yaml() and deploy/seamtrack.yaml.
std::span<const ConfigKey> config_keys();
// The row of `path`, nullptr when there is none.
const ConfigKey* find_config_key(std::string_view path);

ValueRef value_ref(const ConfigKey& key, ServiceConfig& cfg);
// The value as to_yaml() writes it ("500", "\"127.0.0.1:1502\"", "true", "[]").
std::string value_text(const ConfigKey& key, const ServiceConfig& cfg);
// The default: value_text() of a default ServiceConfig.
std::string default_text(const ConfigKey& key);

// Every key with value_text(), in table order.
std::vector<std::pair<std::string, std::string>> config_values(const ServiceConfig& cfg);

// A section's keys and subsections in table order, for the YAML reader and writer
// and validate(): the root is the file's top level.
struct ConfigSection {
    std::string name;                      // "roi" (the root: "")
    std::string path;                      // "camera.roi" (the root: "")
    const ConfigKey* key = nullptr;        // a key: its row; a section: nullptr
    std::vector<ConfigSection> children;   // a section's keys and subsections
    // Rules over several of its keys, run after them (nullptr: none).
    void (*check)(const config_detail::Checker&, const ServiceConfig&) = nullptr;
};
const ConfigSection& config_tree();

}  // namespace seamtrack::service
