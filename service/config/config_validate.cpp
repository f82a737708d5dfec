// Range and consistency checks of a ServiceConfig, from the key table
// (config_keys.cpp): every key's range and rules in table order, each section's
// rules after its keys. The first bad key is reported as
// "FILE: key.path: what is wrong (got VALUE)".
#include <cmath>
#include <string>
#include <variant>

#include "service/config/config_detail.hpp"
#include "service/config/config_keys.hpp"
#include "service/config/service_config.hpp"

namespace seamtrack::service {

namespace config_detail {

void Checker::fail(const std::string& key, const std::string& what, const std::string& got) const {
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

namespace {

bool in_range(double v, const ValueRange& r) {
    if (r.also && v == *r.also) return true;
    return std::isfinite(v) && (r.lo_open ? v > r.lo : v >= r.lo) && (r.hi_open ? v < r.hi : v <= r.hi);
}

std::string integer_range_text(const ValueRange& r) {
    return "must be " + std::to_string(static_cast<long long>(r.lo)) + ".." +
           std::to_string(static_cast<long long>(r.hi));
}

// An integer kind outside its range: the table's message, or "must be LO..HI[ ms]".
void check_integer(const Checker& k, const std::string& key, const ValueRange& r, long double v,
                   const std::string& got, const char* unit) {
    const bool ok = (r.also && v == static_cast<long double>(*r.also)) || (v >= r.lo && v <= r.hi);
    if (ok) return;
    if (r.what.empty()) k.fail(key, integer_range_text(r) + unit, got);
    k.fail(key, std::string(r.what), format_number(static_cast<double>(v)));  // as a real number's message
}

void check_value(const Checker& k, const std::string& path, const ValueRange& r, const ValueRef& ref) {
    if (!r.checked) return;
    if (const auto* d = std::get_if<double*>(&ref)) {
        k.require(in_range(**d, r), path, std::string(r.what), **d);
    } else if (const auto* i = std::get_if<int*>(&ref)) {
        check_integer(k, path, r, **i, std::to_string(**i), "");
    } else if (const auto* ms = std::get_if<std::chrono::milliseconds*>(&ref)) {
        check_integer(k, path, r, static_cast<long double>((*ms)->count()), std::to_string((*ms)->count()), " ms");
    } else if (const auto* n = std::get_if<CountRef>(&ref)) {
        check_integer(k, path, r, static_cast<long double>(*n->value), std::to_string(*n->value), "");
    } else {
        throw std::logic_error(path + ": a range on a key that is not a number");
    }
}

void check_range(const Checker& k, const ConfigKey& key, const ServiceConfig& cfg) {
    check_value(k, std::string(key.path), key.range, value_ref(key, const_cast<ServiceConfig&>(cfg)));  // read only
}

// jobs: each job's keys in table order, as the top-level keys.
void check_jobs(const Checker& k, const ServiceConfig& cfg) {
    if (cfg.jobs.size() > kMaxJobs)
        k.fail("jobs", "at most " + std::to_string(kMaxJobs) + " jobs", std::to_string(cfg.jobs.size()));
    for (std::size_t i = 0; i < cfg.jobs.size(); ++i) {
        const std::string at = "jobs[" + std::to_string(i) + "]";
        JobConfig& job = const_cast<JobConfig&>(cfg.jobs[i]);  // read only
        for (const JobKey& key : job_keys()) {
            check_value(k, at + "." + std::string(key.name), key.range, key.member(job));
            if (key.check != nullptr) key.check(k, cfg, job, at);
        }
    }
}

void check_section(const Checker& k, const ConfigSection& section, const ServiceConfig& cfg) {
    for (const ConfigSection& child : section.children) {
        if (child.key != nullptr) {
            check_range(k, *child.key, cfg);
            if (child.key->check != nullptr) child.key->check(k, cfg);
        } else {
            check_section(k, child, cfg);
        }
    }
    if (section.check != nullptr) section.check(k, cfg);
}

}  // namespace

void validate_with_origins(const ServiceConfig& cfg, const FlagOrigins& flags) {
    const Checker k(cfg, flags);
    check_section(k, config_tree(), cfg);
    check_jobs(k, cfg);
}

}  // namespace config_detail

void validate(const ServiceConfig& cfg) { config_detail::validate_with_origins(cfg, {}); }

}  // namespace seamtrack::service
