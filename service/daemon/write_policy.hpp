// Who may use seamtrackd's write endpoints over HTTP (POST /record): off unless
// http.allow_write, then only from the allow-list (IPv4 literals, empty =
// everyone: the rule of modbus.allowed_clients), and at most one accepted
// request per http.write_min_interval_ms across all clients. Pure and
// thread-safe; the time is handed in.
#pragma once

#include <chrono>
#include <cstdint>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "clock/clock.hpp"

namespace seamtrack::service {

enum class WriteVerdict : std::uint8_t {
    kAllowed,
    kDisabled,        // http.allow_write is false: 403
    kAddressRefused,  // not in http.write_allowed_clients: 403
    kRateLimited,     // within write_min_interval of the last accepted one: 429
};
int http_status(WriteVerdict v);
const char* to_string(WriteVerdict v);

struct WritePolicyConfig {
    bool allow = false;
    std::vector<std::string> allowed_clients{"127.0.0.1"};
    std::chrono::milliseconds min_interval{2000};
};

class WritePolicy {
public:
    explicit WritePolicy(WritePolicyConfig cfg) : cfg_(std::move(cfg)) {}
    // remote: the peer's IPv4 address as text. An accepted request starts the interval;
    // refused ones do not.
    WriteVerdict check(const std::string& remote, SteadyTime now);

private:
    WritePolicyConfig cfg_;
    std::mutex mu_;
    std::optional<SteadyTime> last_accepted_;
};

}  // namespace seamtrack::service
