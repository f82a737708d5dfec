// The spacing self-check end to end: seamtrackd on a dataset rendered with a spacing
// 20% off its prior (meta.json line_spacing_mm) raises the calibration warning in
// /metrics and /status; the same scene at its prior does not.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "daemon_test_support.hpp"
#include "service/eval/synth.hpp"

using namespace seamtrack;
using namespace seamtrack::test;

namespace {

eval::SynthOptions scene(double rendered_mm, double prior_mm) {
    eval::SynthOptions o;
    o.spec.line_spacing_mm = rendered_mm;
    o.prior_spacing_mm = prior_mm;
    o.frames = 24;
    o.seed = 5;
    o.row_step = 8;
    o.force = true;
    return o;
}

struct Outcome {
    bool fired = false;
    int frames_when_fired = -1;  // engine frames processed when /status first said mismatch
    double seconds_when_fired = -1;
    double ratio = NAN;
    int tracked_checks = 0;  // samples in the window at the end
};

// Runs seamtrackd on the dataset until the warning fires or `frames` were processed.
Outcome run(const std::string& name, const eval::SynthOptions& o, int frames) {
    RemoveOnExit data{temp_dir("spacing-data-" + name)};
    const std::string ds = data.dir + "/ds";
    eval::write_synth_dataset(ds, o);
    std::string yaml = "camera: {frame_rate_hz: 20, loop: true}\nengine: {spacing_warning_frames: 20}\n";
    Daemon d("spacing-" + name, yaml, {"--camera", "file:" + ds});
    RemoveOnExit daemon_dir{d.dir};
    Outcome out;
    EXPECT_TRUE(d.wait_http(20s)) << d.proc.log();
    const auto t0 = std::chrono::steady_clock::now();
    const auto end = t0 + (kTimingMeaningful ? 40s : 120s);
    for (int polls = 0; polls < 2000 && std::chrono::steady_clock::now() < end; ++polls) {
        std::this_thread::sleep_for(50ms);
        const auto st = fetch_status(d.http_port);
        if (!st || !st->is_object() || !st->contains("spacing_check")) continue;
        const auto& sc = (*st)["spacing_check"];
        const int processed = (*st)["engine"]["frames"].get<int>();
        out.tracked_checks = sc["frames"].get<int>();
        if (sc["ratio"].is_number()) out.ratio = sc["ratio"].get<double>();
        if (sc["mismatch"].get<bool>() && !out.fired) {
            out.fired = true;
            out.frames_when_fired = processed;
            out.seconds_when_fired = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
            // /metrics follows within the supervisor's slow period (100 ms).
            EXPECT_TRUE(wait_for([&] { return metric(d.http_port, "seamtrack_spacing_mismatch") == 1.0; }, 3s, 50ms));
            EXPECT_NEAR(metric(d.http_port, "seamtrack_spacing_ratio"), out.ratio, 0.05);
            break;
        }
        if (processed >= frames) break;
    }
    const auto st = d.proc.stop(SIGTERM, 10s);
    EXPECT_TRUE(st) << d.proc.log();
    return out;
}

TEST(SeamtrackdSpacingWarning, SpacingTwentyPercentOffThePriorRaisesTheCalibrationWarning) {
    const Outcome o = run("off", scene(42.0, 35.0), 200);
    ASSERT_TRUE(o.fired) << "ratio " << o.ratio << ", window " << o.tracked_checks;
    EXPECT_NEAR(o.ratio, 1.2, 0.05);
    // The window (20 tracked frames) must fill first: not on the first frames.
    EXPECT_GE(o.frames_when_fired, 20);
    std::printf("spacing 42 mm against a 35 mm prior: warning after %d frames (%.1f s), ratio %.3f\n",
                o.frames_when_fired, o.seconds_when_fired, o.ratio);
}

TEST(SeamtrackdSpacingWarning, SpacingAtThePriorRaisesNoWarning) {
    const Outcome o = run("at", scene(35.0, 0.0), 80);
    EXPECT_FALSE(o.fired) << "ratio " << o.ratio;
    ASSERT_EQ(o.tracked_checks, 20) << "the window never filled: the check was not exercised";
    EXPECT_NEAR(o.ratio, 1.0, 0.03);
    std::printf("spacing at the prior: no warning, ratio %.3f\n", o.ratio);
}

}  // namespace
