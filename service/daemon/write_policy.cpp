#include "service/daemon/write_policy.hpp"

#include <algorithm>

namespace seamtrack::service {

int http_status(WriteVerdict v) {
    switch (v) {
        case WriteVerdict::kAllowed: return 200;
        case WriteVerdict::kDisabled:
        case WriteVerdict::kAddressRefused: return 403;
        case WriteVerdict::kRateLimited: return 429;
    }
    return 403;
}

const char* to_string(WriteVerdict v) {
    switch (v) {
        case WriteVerdict::kAllowed: return "allowed";
        case WriteVerdict::kDisabled: return "write endpoints are off (http.allow_write: false)";
        case WriteVerdict::kAddressRefused: return "this address may not write (http.write_allowed_clients)";
        case WriteVerdict::kRateLimited: return "too many write requests (http.write_min_interval_ms)";
    }
    return "refused";
}

WriteVerdict WritePolicy::check(const std::string& remote, SteadyTime now) {
    if (!cfg_.allow) return WriteVerdict::kDisabled;
    const auto& list = cfg_.allowed_clients;
    if (!list.empty() && std::find(list.begin(), list.end(), remote) == list.end())
        return WriteVerdict::kAddressRefused;
    std::lock_guard lk(mu_);
    if (last_accepted_ && now - *last_accepted_ < cfg_.min_interval) return WriteVerdict::kRateLimited;
    last_accepted_ = now;
    return WriteVerdict::kAllowed;
}

}  // namespace seamtrack::service
