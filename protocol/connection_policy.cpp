#include "protocol/connection_policy.hpp"

namespace protocol {

TimeoutVerdict check_timeouts(const ConnectionTiming& t, SteadyTime now, const TimeoutLimits& limits) {
    if (t.partial) {
        if (now - t.last_byte > limits.byte_timeout) return TimeoutVerdict::kByteTimeout;
        if (now - t.frame_started > limits.frame_timeout) return TimeoutVerdict::kFrameTimeout;
    }
    if (now - t.last_request > limits.idle_timeout) return TimeoutVerdict::kIdle;
    return TimeoutVerdict::kKeep;
}

std::optional<std::size_t> choose_eviction(std::span<const ConnectionTiming> connections, SteadyTime now,
                                           std::chrono::milliseconds min_idle) {
    std::optional<std::size_t> best;
    for (std::size_t i = 0; i < connections.size(); ++i) {
        const auto& c = connections[i];
        if (c.partial) continue;
        if (now - c.last_request < min_idle) continue;
        if (!best || c.last_request < connections[*best].last_request) best = i;
    }
    return best;
}

}  // namespace protocol
