#include <gtest/gtest.h>

#include <vector>

#include "protocol/connection_policy.hpp"

using namespace protocol;
using namespace std::chrono_literals;

namespace {
const SteadyTime kT0 = SteadyTime{} + 1h;
}

TEST(ProtocolConnectionPolicy, IdleTimeout) {
    TimeoutLimits l;
    l.idle_timeout = 5s;
    ConnectionTiming t{kT0, kT0, kT0, false};
    EXPECT_EQ(check_timeouts(t, kT0 + 5s, l), TimeoutVerdict::kKeep);
    EXPECT_EQ(check_timeouts(t, kT0 + 5s + 1ms, l), TimeoutVerdict::kIdle);
}

TEST(ProtocolConnectionPolicy, ByteAndFrameTimeoutOnlyWithPartialFrame) {
    TimeoutLimits l;
    l.byte_timeout = 50ms;
    l.frame_timeout = 500ms;
    ConnectionTiming t{kT0, kT0, kT0, true};
    EXPECT_EQ(check_timeouts(t, kT0 + 50ms, l), TimeoutVerdict::kKeep);
    EXPECT_EQ(check_timeouts(t, kT0 + 51ms, l), TimeoutVerdict::kByteTimeout);
    // A byte every 40 ms keeps the byte timer happy but not the frame timer.
    t.last_byte = kT0 + 480ms;
    EXPECT_EQ(check_timeouts(t, kT0 + 500ms, l), TimeoutVerdict::kKeep);
    EXPECT_EQ(check_timeouts(t, kT0 + 501ms, l), TimeoutVerdict::kFrameTimeout);
    t.partial = false;
    EXPECT_EQ(check_timeouts(t, kT0 + 10s, l), TimeoutVerdict::kKeep);
}

TEST(ProtocolConnectionPolicy, EvictsOldestIdleOnly) {
    std::vector<ConnectionTiming> c(3);
    c[0] = {kT0 + 2s, kT0 + 2s, kT0, false};
    c[1] = {kT0 + 1s, kT0 + 1s, kT0, false};  // oldest
    c[2] = {kT0 + 3s, kT0 + 3s, kT0, false};
    EXPECT_EQ(choose_eviction(c, kT0 + 10s, 1000ms), std::optional<std::size_t>(1));
    c[1].partial = true;  // mid-frame: not idle
    EXPECT_EQ(choose_eviction(c, kT0 + 10s, 1000ms), std::optional<std::size_t>(0));
    // Everyone active within min_idle: refuse newcomer.
    EXPECT_EQ(choose_eviction(c, kT0 + 2500ms, 1000ms), std::nullopt);
    EXPECT_EQ(choose_eviction(std::span<const ConnectionTiming>{}, kT0, 0ms), std::nullopt);
}
