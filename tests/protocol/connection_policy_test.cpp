#include <gtest/gtest.h>

#include <vector>

#include "protocol/connection_policy.hpp"

using namespace protocol;
using namespace std::chrono_literals;

namespace {
const SteadyTime kStart = SteadyTime{} + 1h;
}

TEST(ProtocolConnectionPolicy, IdleTimeout) {
    TimeoutLimits l;
    l.idle_timeout = 5s;
    ConnectionTiming t{kStart, kStart, kStart, false};
    EXPECT_EQ(check_timeouts(t, kStart + 5s, l), TimeoutVerdict::kKeep);
    EXPECT_EQ(check_timeouts(t, kStart + 5s + 1ms, l), TimeoutVerdict::kIdle);
}

TEST(ProtocolConnectionPolicy, ByteAndFrameTimeoutOnlyWithPartialFrame) {
    TimeoutLimits l;
    l.byte_timeout = 50ms;
    l.frame_timeout = 500ms;
    ConnectionTiming t{kStart, kStart, kStart, true};
    EXPECT_EQ(check_timeouts(t, kStart + 50ms, l), TimeoutVerdict::kKeep);
    EXPECT_EQ(check_timeouts(t, kStart + 51ms, l), TimeoutVerdict::kByteTimeout);
    // A byte every 40 ms keeps the byte timer happy but not the frame timer.
    t.last_byte = kStart + 480ms;
    EXPECT_EQ(check_timeouts(t, kStart + 500ms, l), TimeoutVerdict::kKeep);
    EXPECT_EQ(check_timeouts(t, kStart + 501ms, l), TimeoutVerdict::kFrameTimeout);
    t.partial = false;
    EXPECT_EQ(check_timeouts(t, kStart + 10s, l), TimeoutVerdict::kKeep);
}

TEST(ProtocolConnectionPolicy, EvictsOldestIdleOnly) {
    std::vector<ConnectionTiming> c(3);
    c[0] = {kStart + 2s, kStart + 2s, kStart, false};
    c[1] = {kStart + 1s, kStart + 1s, kStart, false};  // oldest
    c[2] = {kStart + 3s, kStart + 3s, kStart, false};
    EXPECT_EQ(choose_eviction(c, kStart + 10s, 1000ms), std::optional<std::size_t>(1));
    c[1].partial = true;  // mid-frame: not idle
    EXPECT_EQ(choose_eviction(c, kStart + 10s, 1000ms), std::optional<std::size_t>(0));
    // Everyone active within min_idle: refuse newcomer.
    EXPECT_EQ(choose_eviction(c, kStart + 2500ms, 1000ms), std::nullopt);
    EXPECT_EQ(choose_eviction(std::span<const ConnectionTiming>{}, kStart, 0ms), std::nullopt);
}
