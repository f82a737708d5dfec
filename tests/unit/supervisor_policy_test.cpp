// The supervisor's decisions as pure functions of what it saw and the time:
// no thread, no clock, no sleep.
#include <gtest/gtest.h>

#include <cmath>

#include "service/daemon/published_measurement.hpp"
#include "service/daemon/supervisor_policy.hpp"

using namespace seamtrack;
using namespace seamtrack::service;
using namespace std::chrono_literals;

namespace {

const SteadyTime kT0 = SteadyTime{} + 1h;
const SupervisorLimits kLimits{500ms, 100ms};

SourceStats streaming(std::uint64_t delivered, std::uint64_t rejected = 0) {
    SourceStats s;
    s.state = SourceState::kStreaming;
    s.connected = true;
    s.frames_delivered = delivered;
    s.rejected_frames = rejected;
    return s;
}

protocol::Measurement good_result() {
    protocol::Measurement m;
    m.found = true;
    m.camera_connected = true;
    return m;
}

// A good last result flagged after verdict `v`: the result as re-published, and what flagging did.
struct Flagged {
    protocol::Measurement result;
    ResultFlagging flagging;
};
Flagged flag_a_good_result(const SupervisorVerdict& v) {
    Flagged f{good_result(), {}};
    f.flagging = flag_last_result(f.result, v);
    return f;
}

}  // namespace

TEST(SupervisorPolicy, OneFrameLongerThanTheStallLimitIsAStall) {
    const DeliveryWatch w{1, 0, kT0};
    EXPECT_FALSE(evaluate(streaming(1), std::nullopt, kT0 + 10s, w, kLimits).stalled) << "idle is no stall";
    EXPECT_FALSE(evaluate(streaming(1), kT0, kT0 + 500ms, w, kLimits).stalled) << "at the limit";
    EXPECT_TRUE(evaluate(streaming(1), kT0, kT0 + 501ms, w, kLimits).stalled);
}

TEST(SupervisorPolicy, ALostCameraClearsTheConnectedBitOnce) {
    SourceStats lost = streaming(5);
    lost.connected = false;
    lost.state = SourceState::kDisconnected;
    const SupervisorVerdict v = evaluate(lost, std::nullopt, kT0, DeliveryWatch{5, 0, kT0}, kLimits);
    EXPECT_FALSE(v.camera_connected);
    EXPECT_FALSE(v.bad_frames_only);
    auto [m, r] = flag_a_good_result(v);
    EXPECT_TRUE(r.changed);
    EXPECT_FALSE(m.camera_connected);
    EXPECT_FALSE(m.fault);
    EXPECT_FALSE(flag_last_result(m, v).changed) << "flagged already: nothing to re-publish";
}

TEST(SupervisorPolicy, OnlyUnusableFramesForLongerThanTheLimitIsAFault) {
    DeliveryWatch w;
    SupervisorVerdict v = evaluate(streaming(3), std::nullopt, kT0, w, kLimits);  // a delivery: noted
    EXPECT_EQ(v.watch.seen_delivered, 3u);
    EXPECT_EQ(v.watch.last_delivery, kT0);
    w = v.watch;
    v = evaluate(streaming(3, 4), std::nullopt, kT0 + 100ms, w, kLimits);
    EXPECT_FALSE(v.bad_frames_only) << "at the limit";
    v = evaluate(streaming(3, 5), std::nullopt, kT0 + 101ms, w, kLimits);
    EXPECT_TRUE(v.bad_frames_only);
    EXPECT_EQ(v.since_delivery, 101ms);
    const auto [m, r] = flag_a_good_result(v);
    EXPECT_TRUE(r.changed);
    EXPECT_TRUE(r.flagged_bad_frames);
    EXPECT_TRUE(m.fault);
    // A good frame again: the watch moves on, no fault.
    v = evaluate(streaming(4, 5), std::nullopt, kT0 + 200ms, v.watch, kLimits);
    EXPECT_FALSE(v.bad_frames_only);
    EXPECT_EQ(v.watch.last_delivery, kT0 + 200ms);
    // Quiet (no frames at all, none refused) is stale, not a fault.
    EXPECT_FALSE(evaluate(streaming(4, 5), std::nullopt, kT0 + 10s, v.watch, kLimits).bad_frames_only);
}

TEST(SupervisorPolicy, AStallSetsTheFaultBitAndIsNotReportedAsBadFrames) {
    SupervisorVerdict v = evaluate(streaming(3, 5), kT0, kT0 + 1s, DeliveryWatch{3, 0, kT0}, kLimits);
    ASSERT_TRUE(v.stalled);
    ASSERT_TRUE(v.bad_frames_only);
    const auto [m, r] = flag_a_good_result(v);
    EXPECT_TRUE(m.fault);
    EXPECT_TRUE(r.changed);
    EXPECT_FALSE(r.flagged_bad_frames);
}

TEST(PublishedMeasurement, ModesMapBothWays) {
    for (const auto m : {vision::EngineMode::kDetecting, vision::EngineMode::kTracking, vision::EngineMode::kLost})
        EXPECT_EQ(to_engine_mode(to_protocol(m)), m);
    EXPECT_EQ(to_protocol(vision::EngineMode::kTracking), protocol::Mode::kTracking);
    EXPECT_EQ(to_protocol(vision::EngineMode::kLost), protocol::Mode::kLost);
}

TEST(PublishedMeasurement, FoundOnlyWhenEnabledAndBothLinesConfident) {
    vision::Measurement m;
    m.found = true;
    m.mode = vision::EngineMode::kTracking;
    m.confidence = {0.9, 0.6};
    m.offset_mm = {1.5, -2.5};
    const FrameStamp stamp{7, 42, kT0};
    const protocol::Measurement p = to_published(m, stamp, true, 0.5);
    EXPECT_TRUE(p.found);
    EXPECT_EQ(p.sequence, 7u);
    EXPECT_EQ(p.frame_id, 42u);
    EXPECT_EQ(p.capture_time, kT0);
    EXPECT_EQ(p.mode, protocol::Mode::kTracking);
    EXPECT_EQ(p.calibration_offset_mm, 1.5);
    EXPECT_EQ(p.groove_offset_mm, -2.5);
    EXPECT_EQ(p.confidence_calibration, 0.9);
    EXPECT_EQ(p.confidence_groove, 0.6);
    EXPECT_TRUE(p.camera_connected);
    EXPECT_FALSE(p.fault);
    EXPECT_FALSE(to_published(m, stamp, false, 0.5).found) << "disabled";
    EXPECT_FALSE(to_published(m, stamp, true, 0.7).found) << "one line below the threshold";
    const protocol::Measurement r = refused_frame(stamp);
    EXPECT_TRUE(r.fault);
    EXPECT_FALSE(r.found);
    EXPECT_TRUE(r.camera_connected);
    EXPECT_TRUE(std::isnan(r.groove_offset_mm));
    EXPECT_TRUE(std::isnan(r.calibration_offset_mm));
}
