// Registers 8-9 (groove offset), 14-15 (heading) and 16-17 (curvature) against the
// plate-frame truth at the torch row: datasets rendered by the scene generator at
// test time (straight, angled, curved), each played through seamtrackd --camera
// file:DIR and read by a mock PLC on 127.0.0.1, compared with plate_truth.csv.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <vector>

#include "daemon_test_support.hpp"
#include "dataset/dataset.hpp"
#include "service/eval/synth.hpp"

using namespace seamtrack;
using namespace seamtrack::test;
namespace reg = protocol::reg;
namespace sb = protocol::status_bit;

namespace {

struct Case {
    const char* name;
    double pitch_deg, heading_deg, curvature_per_m;
};

void PrintTo(const Case& c, std::ostream* os) {
    *os << c.name << " (pitch " << c.pitch_deg << ", heading " << c.heading_deg << ", curvature " << c.curvature_per_m
        << ")";
}

struct Reading {
    double groove_mm, heading_deg, curvature_per_m;
};

eval::SynthOptions synth_options(const Case& c) {
    eval::SynthOptions o;
    auto& cam = o.spec.camera;
    cam.width = 640;
    cam.height = 480;
    cam.cx = 319.5;
    cam.cy = 239.5;
    cam.focal_px = 1700;
    cam.pitch_deg = c.pitch_deg;
    o.spec.heading_deg = c.heading_deg;
    o.spec.curvature_per_m = c.curvature_per_m;
    o.frames = 24;
    o.seed = 7;
    o.row_step = 8;
    o.force = true;
    return o;  // default distractors: rust, scratches, glare, worn calibration line, noise
}

class SeamtrackdPlateQuantities : public ::testing::TestWithParam<Case> {};

TEST_P(SeamtrackdPlateQuantities, RegistersMatchThePlateTruthAtTheTorchRow) {
    const Case& c = GetParam();
    RemoveOnExit data{temp_dir(std::string("platequant-data-") + c.name)};
    const std::string ds = data.dir + "/ds";
    eval::write_synth_dataset(ds, synth_options(c));
    const eval::DatasetMeta meta = eval::load_meta(ds);
    const auto truth = eval::load_plate_truth(ds, meta);
    ASSERT_TRUE(truth.has_value());
    ASSERT_EQ(truth->frames.size(), static_cast<std::size_t>(meta.frames));

    // 15 frames/s: well within what the engine manages on a busy machine, so it sees most frames.
    // Under a sanitizer the engine manages a few frames a second: results would go stale
    // (valid drops at 200 ms) before the PLC reads them. This test is about the values.
    std::string yaml = "camera: {frame_rate_hz: 15, loop: true}\n";
    if (!kTimingMeaningful) yaml += "modbus: {stale_limit_ms: 2000}\n";
    Daemon d(std::string("platequant-") + c.name, yaml, {"--camera", "file:" + ds});
    RemoveOnExit daemon_dir{d.dir};
    ASSERT_TRUE(d.wait_http(20s)) << d.proc.log();
    MockPlc plc(d.modbus_port);
    ASSERT_TRUE(wait_for([&] { return plc.connect(); }, 5s));

    // Collect one valid reading per distinct dataset frame (frame ids continue across loops).
    std::map<std::int64_t, Reading> seen;
    const auto end = std::chrono::steady_clock::now() + (kTimingMeaningful ? 15s : 60s);
    for (int polls = 0; polls < 2000 && seen.size() < 20 && std::chrono::steady_clock::now() < end; ++polls) {
        std::this_thread::sleep_for(15ms);
        const auto r = plc.read_all();
        ASSERT_TRUE(r);
        if (!bit(*r, sb::valid)) continue;
        const auto n = static_cast<std::int64_t>(u32(*r, reg::frame_id) % static_cast<std::uint32_t>(meta.frames));
        if (seen.count(n)) continue;
        // A valid image has finite values: no INT32_MIN here.
        ASSERT_NE(i32(*r, reg::heading_cdeg), INT32_MIN);
        ASSERT_NE(i32(*r, reg::curvature_upm), INT32_MIN);
        seen[n] = Reading{i32(*r, reg::groove_offset_um) / 1000.0, i32(*r, reg::heading_cdeg) / 100.0,
                          i32(*r, reg::curvature_upm) / 1e6};
    }
    const auto st = d.proc.stop(SIGTERM, 10s);
    ASSERT_TRUE(st) << d.proc.log();
    EXPECT_EQ(WEXITSTATUS(*st), 0) << d.proc.log();

    // The frames compared really were valid, and enough of them.
    ASSERT_GE(seen.size(), 12u) << "valid frames seen: " << seen.size() << "\n" << d.proc.log();
    std::vector<double> groove_err;
    double worst_heading = 0, worst_curv = 0;
    for (const auto& [n, m] : seen) {
        const eval::PlateTruthRow& t = truth->frames.at(n);
        SCOPED_TRACE(testing::Message() << c.name << " frame " << n);
        EXPECT_NEAR(m.heading_deg, t.heading_deg, 0.2);
        EXPECT_NEAR(m.curvature_per_m, t.curvature_per_m, std::max(0.3, 0.15 * std::abs(t.curvature_per_m)));
        groove_err.push_back(std::abs(m.groove_mm - t.offset_mm[1]));
        worst_heading = std::max(worst_heading, std::abs(m.heading_deg - t.heading_deg));
        worst_curv = std::max(worst_curv, std::abs(m.curvature_per_m - t.curvature_per_m));
    }
    EXPECT_LE(median(groove_err), 0.1);
    RecordProperty("frames", static_cast<int>(seen.size()));
    std::printf("%s: %zu valid frames, max |heading err| %.3f deg, max |curvature err| %.3f /m, groove p50 %.3f mm\n",
                c.name, seen.size(), worst_heading, worst_curv, median(groove_err));
}

INSTANTIATE_TEST_SUITE_P(Paths, SeamtrackdPlateQuantities,
                         ::testing::Values(Case{"straight", 0, 0, 0}, Case{"angled", 5, 5, 0},
                                           Case{"curved", 10, 2, 3.5}),
                         [](const auto& info) { return std::string(info.param.name); });

}  // namespace
