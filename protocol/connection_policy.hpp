// Pure, clock-driven connection policies of the server (timeouts, eviction),
// separated from the socket code so they are tested without sleeping.
#pragma once

#include <chrono>
#include <cstddef>
#include <optional>
#include <span>

#include "protocol/clock.hpp"

namespace protocol {

struct ConnectionTiming {
    SteadyTime last_request{};   // connect time or time of the last complete request
    SteadyTime last_byte{};      // time of the last received byte
    SteadyTime frame_started{};  // first byte of the pending partial frame
    bool partial = false;        // a partial ADU is buffered
};

struct TimeoutLimits {
    std::chrono::milliseconds byte_timeout{50};    // max gap between bytes inside one ADU
    std::chrono::milliseconds frame_timeout{500};  // max time to complete one started ADU
    std::chrono::milliseconds idle_timeout{60000}; // max time without a complete request
};

enum class TimeoutVerdict { kKeep, kByteTimeout, kFrameTimeout, kIdle };

[[nodiscard]] TimeoutVerdict check_timeouts(const ConnectionTiming& t, SteadyTime now, const TimeoutLimits& limits);

// At the connection cap: index of the connection to drop for a newcomer — the
// one idle the longest (oldest last_request, no partial frame pending), if it
// has been idle at least `min_idle`. nullopt -> refuse the newcomer.
[[nodiscard]] std::optional<std::size_t> choose_eviction(std::span<const ConnectionTiming> connections,
                                                         SteadyTime now, std::chrono::milliseconds min_idle);

}  // namespace protocol
