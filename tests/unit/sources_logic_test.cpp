// Pure logic of the GigE source: frame-id unwrapping and gaps, reconnect
// backoff, host timestamp -> steady clock. No camera needed.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdint>

#include "service/sources/gige_camera_source.hpp"

using seamtrack::service::gige_detail::backoff_delay;
using seamtrack::service::gige_detail::FrameIdUnwrapper;
using seamtrack::service::gige_detail::realtime_ns_to_steady;
using namespace std::chrono_literals;

TEST(SourcesIdUnwrap, ConsecutiveIdsHaveNoGaps) {
    FrameIdUnwrapper u;
    auto r = u.next(65400);
    EXPECT_EQ(r.id, 65400u);
    EXPECT_EQ(r.missing, 0u);
    for (std::uint64_t i = 65401; i <= 65535; ++i) {
        r = u.next(i);
        EXPECT_EQ(r.id, i);
        EXPECT_EQ(r.missing, 0u);
        EXPECT_FALSE(r.duplicate);
    }
}

TEST(SourcesIdUnwrap, WrapSkippingZeroIsNotALoss) {
    FrameIdUnwrapper u;
    u.next(65534);
    u.next(65535);
    auto r = u.next(1);  // GigE Vision skips the invalid id 0
    EXPECT_EQ(r.id, 65536u + 1u);
    EXPECT_EQ(r.missing, 0u);
    r = u.next(2);
    EXPECT_EQ(r.id, 65536u + 2u);
    EXPECT_EQ(r.missing, 0u);
}

TEST(SourcesIdUnwrap, GapsAcrossTheWrapAreCounted) {
    FrameIdUnwrapper u;
    u.next(65533);
    auto r = u.next(3);  // lost 65534, 65535, 1, 2 (0 is not an id)
    EXPECT_EQ(r.id, 65536u + 3u);
    EXPECT_EQ(r.missing, 4u);
    r = u.next(10);  // lost 4..9
    EXPECT_EQ(r.missing, 6u);
    EXPECT_EQ(r.id, 65536u + 10u);
}

TEST(SourcesIdUnwrap, CameraThatSendsZeroCountsZero) {
    FrameIdUnwrapper u;
    u.next(65535);
    auto r = u.next(0);
    EXPECT_EQ(r.missing, 0u);
    EXPECT_EQ(r.id, 65536u);
    u.next(1);
    // Second wrap: now 0 is a regular id, so 65535 -> 1 lost one frame.
    for (std::uint64_t i = 2; i <= 65535; ++i) u.next(i);
    r = u.next(1);
    EXPECT_EQ(r.missing, 1u);
    EXPECT_EQ(r.id, 2u * 65536u + 1u);
}

TEST(SourcesIdUnwrap, ManyWrapsStayMonotonic) {
    FrameIdUnwrapper u;
    std::uint64_t raw = 65400, prev = 0, missing = 0;
    for (int i = 0; i < 300000; ++i) {
        raw = raw % 65535 + 1;  // 1..65535, skipping 0
        if (i % 1000 == 999) continue;  // drop one now and then
        const auto r = u.next(raw);
        if (i > 0) {
            EXPECT_GT(r.id, prev);
        }
        missing += r.missing;
        prev = r.id;
    }
    EXPECT_EQ(missing, 300u - 1u);  // the last drop is at i = 299999 (never followed)
}

TEST(SourcesIdUnwrap, DuplicatesAndStaleIdsAreFlagged) {
    FrameIdUnwrapper u;
    u.next(100);
    auto r = u.next(100);
    EXPECT_TRUE(r.duplicate);
    r = u.next(90);
    EXPECT_TRUE(r.duplicate);
    r = u.next(101);
    EXPECT_FALSE(r.duplicate);
    EXPECT_EQ(r.missing, 0u);
}

TEST(SourcesIdUnwrap, RestartedCounterIsRebasedAfterThreeStaleIds) {
    FrameIdUnwrapper u;
    u.next(40000);
    EXPECT_TRUE(u.next(30000).duplicate);  // half a cycle back: older, not a wrap
    EXPECT_TRUE(u.next(30001).duplicate);
    auto r = u.next(30002);  // third in a row: the camera restarted its count
    EXPECT_FALSE(r.duplicate);
    EXPECT_GT(r.id, 40000u);
    EXPECT_EQ(r.id % 65536, 30002u);
    r = u.next(30003);
    EXPECT_EQ(r.missing, 0u);
}

TEST(SourcesIdUnwrap, NewSessionRebasesAboveEverythingSoFar) {
    FrameIdUnwrapper u;
    u.next(65500);
    u.next(65501);
    u.new_session();
    auto r = u.next(65400);  // the restarted camera counts from near 65400 again
    EXPECT_GT(r.id, 65501u);
    EXPECT_EQ(r.id % 65536, 65400u);
    EXPECT_EQ(r.missing, 0u);
    r = u.next(65401);
    EXPECT_EQ(r.missing, 0u);
}

TEST(SourcesIdUnwrap, ExtendedIdsAreTakenAsIs) {
    FrameIdUnwrapper u;
    u.next(1'000'000);
    auto r = u.next(1'000'003);
    EXPECT_EQ(r.id, 1'000'003u);
    EXPECT_EQ(r.missing, 2u);
}

TEST(SourcesBackoff, DoublesFromInitialUpToMax) {
    EXPECT_EQ(backoff_delay(0, 250ms, 4000ms), 250ms);
    EXPECT_EQ(backoff_delay(1, 250ms, 4000ms), 500ms);
    EXPECT_EQ(backoff_delay(2, 250ms, 4000ms), 1000ms);
    EXPECT_EQ(backoff_delay(3, 250ms, 4000ms), 2000ms);
    EXPECT_EQ(backoff_delay(4, 250ms, 4000ms), 4000ms);
    EXPECT_EQ(backoff_delay(5, 250ms, 4000ms), 4000ms);
    EXPECT_EQ(backoff_delay(1'000'000, 250ms, 4000ms), 4000ms);
    EXPECT_EQ(backoff_delay(3, 300ms, 1000ms), 1000ms);
    EXPECT_EQ(backoff_delay(0, 0ms, 0ms), 1ms);        // never a busy loop
    EXPECT_EQ(backoff_delay(2, 500ms, 100ms), 500ms);  // max below initial: initial
}

TEST(SourcesTimestamp, SystemTimestampMapsIntoThePast) {
    const auto steady_now = std::chrono::steady_clock::now();
    const std::int64_t real_now = 1'700'000'000'000'000'000LL;
    auto t = realtime_ns_to_steady(static_cast<std::uint64_t>(real_now - 3'000'000), steady_now, real_now);
    EXPECT_EQ(steady_now - t, std::chrono::nanoseconds(3'000'000));
    // In the future: clamped to now. Zero / implausible: now.
    EXPECT_EQ(realtime_ns_to_steady(static_cast<std::uint64_t>(real_now + 5'000'000), steady_now, real_now), steady_now);
    EXPECT_EQ(realtime_ns_to_steady(0, steady_now, real_now), steady_now);
    EXPECT_EQ(realtime_ns_to_steady(static_cast<std::uint64_t>(real_now - 60'000'000'000LL), steady_now, real_now),
              steady_now);
}
