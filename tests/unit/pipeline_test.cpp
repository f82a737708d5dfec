// The pipeline without a camera: a fake source pushes generated frames (with
// known truth) from the test thread, the engine thread publishes to a real
// Modbus server object; checked through what /status and the registers use.
// The stall, staleness and camera-loss tests run on a fake clock: they move
// time on instead of waiting for it.
#include <gtest/gtest.h>

#include <cmath>
#include <mutex>
#include <thread>

#include <opencv2/core.hpp>

#include "clock/fake_clock.hpp"
#include "clock/steady_clock.hpp"
#include "service/daemon/latest_frame_slot.hpp"
#include "service/daemon/metrics.hpp"
#include "service/daemon/pipeline.hpp"
#include "sim/scene_generator.hpp"
#include "tests/support/wait_until.hpp"

using namespace seamtrack;
using namespace seamtrack::service;
using namespace std::chrono_literals;

namespace {

class FakeSource : public FrameSource {
public:
    explicit FakeSource(std::shared_ptr<const Clock> clock) : clock_(std::move(clock)) {}
    void start(Sink sink) override {
        std::lock_guard lock(mu_);
        sink_ = std::move(sink);
        stats_.state = SourceState::kStreaming;
        stats_.connected = true;
    }
    void stop() override {
        std::lock_guard lock(mu_);
        sink_ = nullptr;
        stats_.state = SourceState::kStopped;
        stats_.connected = false;
    }
    SourceStats stats() const override {
        std::lock_guard lock(mu_);
        return stats_;
    }
    void push(const cv::Mat& img) {
        Frame f;
        f.gray = img.clone();
        f.sequence = ++seq_;
        f.camera_frame_id = seq_;
        f.capture_time = clock_->now();
        Sink s;
        {
            std::lock_guard lock(mu_);
            s = sink_;
            ++stats_.frames_delivered;
        }
        if (s) s(std::move(f));
    }
    void set_connected(bool c) {
        std::lock_guard lock(mu_);
        stats_.connected = c;
        stats_.state = c ? SourceState::kStreaming : SourceState::kDisconnected;
    }

private:
    std::shared_ptr<const Clock> clock_;
    mutable std::mutex mu_;
    Sink sink_;
    SourceStats stats_;
    std::uint64_t seq_ = 0;
};

vision::SceneSpec scene() {
    vision::SceneSpec s;
    s.camera.width = 640; s.camera.height = 480; s.camera.cx = 319.5; s.camera.cy = 239.5;
    s.rust = 0.3; s.scratches = 0.3; s.glare = 0.2;
    return s;
}

struct Rig {
    std::shared_ptr<const Clock> clock;
    vision::SceneSpec spec = scene();
    vision::SceneGenerator gen{spec, 3};
    FakeSource source{clock};
    protocol::Server server{[] {
        protocol::ServerConfig c;
        c.port = 0;
        return c;
    }()};
    Metrics metrics{"test"};
    std::unique_ptr<Pipeline> pipeline;
    int n = 0;

    explicit Rig(std::chrono::milliseconds stall_limit = 500ms, std::shared_ptr<const Clock> c = steady_clock(),
                 std::vector<PipelineJob> jobs = {})
        : clock(std::move(c)) {
        PipelineConfig pc;
        pc.detector.camera = spec.camera;
        pc.detector.line_spacing_mm = spec.line_spacing_mm;
        pc.jobs = std::move(jobs);
        pc.stall_limit = stall_limit;
        pc.stale_limit = 1000ms;
        pipeline = std::make_unique<Pipeline>(pc, source, server, metrics, clock);
        server.start();
        pipeline->start();
    }
    ~Rig() {
        pipeline->stop();
        server.stop();
    }
    // Pushes one frame (the next of the scene, or `image`) and waits until the engine published it.
    bool step(const cv::Mat& image = {}) {
        const auto before = pipeline->status().frames_processed;
        source.push(image.empty() ? gen.render(static_cast<std::uint64_t>(n++)).image : image);
        return wait([&] { return pipeline->status().frames_processed > before; }, 3s);
    }
    static bool wait(const std::function<bool()>& pred, std::chrono::milliseconds t) {
        return test::wait_until(pred, t, 5ms);
    }
};

}  // namespace

TEST(LatestFrameSlot, KeepsOnlyTheNewestAndCountsTheRest) {
    LatestFrameSlot slot;
    for (std::uint64_t i = 1; i <= 3; ++i) {
        Frame f;
        f.sequence = i;
        slot.put(std::move(f));
    }
    auto f = slot.take(10ms);
    ASSERT_TRUE(f);
    EXPECT_EQ(f->sequence, 3u);
    EXPECT_EQ(slot.superseded(), 2u);
    EXPECT_FALSE(slot.take(10ms));  // nothing new: no frame twice
    slot.close();
    EXPECT_FALSE(slot.take(1000ms));  // closed: returns at once
}

TEST(LatestFrameSlot, ABurstWhileTheEngineIsIdleCostsNoFrameButNeverQueuesMoreThanTwo) {
    LatestFrameSlot slot;
    auto frame = [](std::uint64_t i) {
        Frame f;
        f.sequence = i;
        return f;
    };
    EXPECT_FALSE(slot.put(frame(1), true));
    EXPECT_FALSE(slot.put(frame(2), true));  // engine idle, not yet awake: kept behind frame 1
    EXPECT_EQ(slot.take(10ms)->sequence, 1u);
    EXPECT_EQ(slot.take(10ms)->sequence, 2u);
    EXPECT_EQ(slot.superseded(), 0u);
    slot.put(frame(3), true);
    slot.put(frame(4), true);
    EXPECT_TRUE(slot.put(frame(5), true));  // a third: the oldest goes
    EXPECT_EQ(slot.take(10ms)->sequence, 4u);
    EXPECT_TRUE(slot.put(frame(6), false));  // engine busy: only the newest stays
    EXPECT_EQ(slot.take(10ms)->sequence, 6u);
    EXPECT_FALSE(slot.take(10ms));
    EXPECT_EQ(slot.superseded(), 2u);
    // Two waiting (a burst while idle), then the engine is busy when the next
    // arrives: both waiting frames are dropped and both are counted.
    slot.put(frame(7), true);
    slot.put(frame(8), true);
    EXPECT_TRUE(slot.put(frame(9), false));
    EXPECT_EQ(slot.take(10ms)->sequence, 9u);
    EXPECT_FALSE(slot.take(10ms));
    EXPECT_EQ(slot.superseded(), 4u);
}

TEST(Pipeline, PublishesTrackedResultsAgainstTheTruth) {
    Rig rig;
    for (int i = 0; i < 8; ++i) ASSERT_TRUE(rig.step());
    const PipelineStatus s = rig.pipeline->status();
    ASSERT_TRUE(s.last);
    EXPECT_TRUE(s.valid);
    EXPECT_TRUE(s.last->found);
    EXPECT_EQ(s.last->mode, protocol::Mode::kTracking);
    const vision::SceneFrame truth = rig.gen.render(static_cast<std::uint64_t>(rig.n - 1));
    EXPECT_NEAR(s.last->groove_offset_mm, truth.lateral_mm[vision::kGroove], 0.1);
    EXPECT_NEAR(s.last->calibration_offset_mm, truth.lateral_mm[vision::kCalibration], 0.1);
    EXPECT_EQ(s.last->sequence, 8u);
    EXPECT_GE(s.latency_p99_ms, s.latency_p50_ms);
    EXPECT_GT(s.latency_p50_ms, 0);
    EXPECT_FALSE(s.stalled);
    ASSERT_TRUE(rig.pipeline->snapshot());
    EXPECT_EQ(rig.pipeline->snapshot()->gray.cols, 640);
}

TEST(Pipeline, AFrameOfTheWrongSizeIsAFaultNotACrash) {
    Rig rig;
    ASSERT_TRUE(rig.step());
    const auto before = rig.pipeline->status();
    rig.source.push(cv::Mat(100, 100, CV_8UC1, cv::Scalar(7)));
    ASSERT_TRUE(Rig::wait([&] { return rig.pipeline->status().frames_rejected == 1; }, 3s));
    const PipelineStatus s = rig.pipeline->status();
    ASSERT_TRUE(s.last);
    EXPECT_TRUE(s.last->fault);
    EXPECT_FALSE(s.last->found);
    EXPECT_FALSE(s.valid);
    EXPECT_GT(s.last->sequence, before.last->sequence);  // a fresh "fault", not silence
    EXPECT_NE(s.fault.find("100x100"), std::string::npos) << s.fault;
    ASSERT_TRUE(rig.step());  // a good frame clears it
    EXPECT_TRUE(rig.pipeline->status().fault.empty());
    EXPECT_FALSE(rig.pipeline->status().last->fault);
}

TEST(Pipeline, AStalledEngineIsFlaggedAndTheResultIsNotValid) {
    const auto clock = std::make_shared<FakeClock>();
    Rig rig(100ms, clock);
    for (int i = 0; i < 3; ++i) ASSERT_TRUE(rig.step());
    ASSERT_TRUE(rig.pipeline->status().valid);
    // The engine waits on the pipeline's clock: the stall lasts until the test moves time past it.
    rig.pipeline->inject_engine_stall(std::chrono::hours(1));
    rig.source.push(rig.gen.render(static_cast<std::uint64_t>(rig.n++)).image);
    // Time moves on (20 ms a look) while the engine is on that frame: past the limit, it is a stall.
    ASSERT_TRUE(Rig::wait([&] {
        clock->advance(20ms);
        return rig.pipeline->status().stalled;
    }, 3s)) << "stall not noticed";
    const PipelineStatus s = rig.pipeline->status();
    EXPECT_FALSE(rig.pipeline->healthy());
    EXPECT_FALSE(s.valid);
    ASSERT_TRUE(s.last);
    EXPECT_TRUE(s.last->fault);  // re-published with the fault bit for the PLC
    EXPECT_EQ(s.fault, "engine stalled");
    // The engine comes back: healthy again, fresh results valid again.
    clock->advance(std::chrono::hours(1));
    ASSERT_TRUE(Rig::wait([&] { return !rig.pipeline->status().stalled; }, 2s));
    ASSERT_TRUE(rig.step());
    EXPECT_TRUE(rig.pipeline->healthy());
    EXPECT_TRUE(rig.pipeline->status().valid);
}

TEST(Pipeline, AResultGoesStaleOnThePipelinesClock) {
    const auto clock = std::make_shared<FakeClock>();
    Rig rig(500ms, clock);  // stale limit 1000 ms
    for (int i = 0; i < 3; ++i) ASSERT_TRUE(rig.step());
    ASSERT_TRUE(rig.pipeline->status().valid);
    clock->advance(1000ms);
    EXPECT_TRUE(rig.pipeline->status().valid) << "at the limit: still valid";
    EXPECT_DOUBLE_EQ(rig.pipeline->status().age_ms, 1000.0);
    clock->advance(1ms);
    EXPECT_FALSE(rig.pipeline->status().valid) << "past the limit: stale";
    ASSERT_TRUE(rig.step());  // a fresh frame is valid again
    EXPECT_TRUE(rig.pipeline->status().valid);
}

TEST(Pipeline, ALostCameraClearsTheConnectedBitOfTheLastResult) {
    const auto clock = std::make_shared<FakeClock>();
    Rig rig(500ms, clock);
    for (int i = 0; i < 3; ++i) ASSERT_TRUE(rig.step());
    ASSERT_TRUE(rig.pipeline->status().valid);
    rig.source.set_connected(false);
    ASSERT_TRUE(Rig::wait([&] { return !rig.pipeline->status().last->camera_connected; }, 1s));
    EXPECT_FALSE(rig.pipeline->status().valid);
}

TEST(Pipeline, PlcDisableAndSpacingCommandsReachTheEngine) {
    Rig rig;
    for (int i = 0; i < 3; ++i) ASSERT_TRUE(rig.step());
    ASSERT_TRUE(rig.pipeline->status().valid);
    rig.pipeline->on_command({protocol::CommandKind::kEnable, 0});
    ASSERT_TRUE(rig.step());
    EXPECT_FALSE(rig.pipeline->status().last->found) << "disabled: nothing to steer by";
    EXPECT_FALSE(rig.pipeline->status().valid);
    rig.pipeline->on_command({protocol::CommandKind::kEnable, 1});
    // A new expected spacing restarts the engine with that prior: it detects again.
    rig.pipeline->on_command({protocol::CommandKind::kExpectedSpacing, 3480});
    ASSERT_TRUE(rig.step());
    EXPECT_DOUBLE_EQ(rig.pipeline->status().expected_spacing_mm, 34.8);
    EXPECT_EQ(rig.pipeline->status().engine.frames, 1u) << "a new engine with the new prior";
    for (int i = 0; i < 3; ++i) ASSERT_TRUE(rig.step());
    EXPECT_TRUE(rig.pipeline->status().valid);
    rig.pipeline->on_command({protocol::CommandKind::kExpectedSpacing, 0});  // 0 = back to the configured one
    ASSERT_TRUE(rig.step());
    EXPECT_DOUBLE_EQ(rig.pipeline->status().expected_spacing_mm, rig.spec.line_spacing_mm);
    rig.pipeline->on_command({protocol::CommandKind::kForceRedetect, 1});
    ASSERT_TRUE(rig.step());
    EXPECT_EQ(rig.pipeline->status().plc_redetects, 1u);
    EXPECT_TRUE(rig.pipeline->status().valid) << "re-detected at once on a clean frame";
}

TEST(Pipeline, AJobChangeReDetectsWithTheJobsSettingsAndAMirroredJobFollowsMirroredFrames) {
    PipelineJob normal;
    normal.expected_spacing_mm = 35;
    PipelineJob mirrored = normal;
    mirrored.name = "mirrored";
    mirrored.mirrored = true;
    mirrored.min_confidence = 0.6;
    Rig rig(500ms, steady_clock(), {normal, mirrored});
    for (int i = 0; i < 4; ++i) ASSERT_TRUE(rig.step());
    ASSERT_TRUE(rig.pipeline->status().valid);
    EXPECT_EQ(rig.pipeline->status().job, 0);
    EXPECT_EQ(rig.pipeline->status().job_name, "default");

    // From another thread, as the Modbus server calls it.
    std::thread plc([&] { rig.pipeline->on_command({protocol::CommandKind::kJob, 1}); });
    plc.join();
    // The scene mirrored left-right: the groove left of the calibration line.
    const auto mirrored_frame = [&](std::uint64_t k, vision::SceneFrame& truth) {
        truth = rig.gen.render(k);
        cv::Mat flipped;
        cv::flip(truth.image, flipped, 1);
        return flipped;
    };
    vision::SceneFrame truth;
    ASSERT_TRUE(rig.step(mirrored_frame(10, truth)));
    PipelineStatus s = rig.pipeline->status();
    EXPECT_EQ(s.job, 1);
    EXPECT_EQ(s.job_name, "mirrored");
    EXPECT_TRUE(s.job_mirrored);
    EXPECT_EQ(s.engine.frames, 1u) << "a new engine: nothing of job 0's track carried over";
    ASSERT_TRUE(s.last);
    EXPECT_EQ(s.last->job, 1);
    for (std::uint64_t k = 11; k < 16; ++k) {
        ASSERT_TRUE(rig.step(mirrored_frame(k, truth)));
        s = rig.pipeline->status();
        ASSERT_TRUE(s.valid) << "frame " << k;
        // cx = (width-1)/2: the mirrored plate's lateral positions are the truth negated.
        EXPECT_NEAR(s.last->groove_offset_mm, -truth.lateral_mm[vision::kGroove], 0.1) << k;
        EXPECT_NEAR(s.last->calibration_offset_mm, -truth.lateral_mm[vision::kCalibration], 0.1) << k;
        EXPECT_LT(s.last->groove_offset_mm, s.last->calibration_offset_mm);
        EXPECT_GT(s.last->spacing_mm, 0);
    }
    EXPECT_EQ(s.last->mode, protocol::Mode::kTracking);
    // The snapshot is the camera's image with the lines where they are in it.
    const auto snap = rig.pipeline->snapshot();
    ASSERT_TRUE(snap);
    EXPECT_LT(snap->result.model.a[vision::kGroove], snap->result.model.a[vision::kCalibration]);

    // Back to job 0 on normal frames: a new engine again, and the right lines.
    rig.pipeline->on_command({protocol::CommandKind::kJob, 0});
    ASSERT_TRUE(rig.step());
    EXPECT_EQ(rig.pipeline->status().engine.frames, 1u);
    for (int i = 0; i < 3; ++i) ASSERT_TRUE(rig.step());
    s = rig.pipeline->status();
    ASSERT_TRUE(s.valid);
    EXPECT_EQ(s.last->job, 0);
    const vision::SceneFrame t = rig.gen.render(static_cast<std::uint64_t>(rig.n - 1));
    EXPECT_NEAR(s.last->groove_offset_mm, t.lateral_mm[vision::kGroove], 0.1);
    // A job number the pipeline does not have (the server refuses it first) changes nothing.
    rig.pipeline->on_command({protocol::CommandKind::kJob, 7});
    ASSERT_TRUE(rig.step());
    EXPECT_EQ(rig.pipeline->status().job, 0);
    EXPECT_EQ(rig.pipeline->status().engine.frames, 5u);
}
