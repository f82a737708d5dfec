// Jobs (issue 14, point 6) end to end: seamtrackd on a file source whose dataset
// holds a normal sequence (groove right of the calibration line) followed by the
// same frames mirrored (groove left), with two jobs configured: 0 the default,
// 1 mirrored (line_order: left). A mock PLC on 127.0.0.1 switches jobs as the
// sequence turns over, and in both the offsets follow the right lines (against
// the plate truth, mirrored for the second half). An unknown job number is
// refused with exception 03 and changes nothing.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "daemon_test_support.hpp"
#include "dataset/dataset.hpp"
#include "service/eval/synth.hpp"

using namespace seamtrack;
using namespace seamtrack::test;
namespace reg = protocol::reg;
namespace sb = protocol::status_bit;

namespace {

constexpr int kHalf = 16;  // frames 0..15 as rendered, 16..31 the same mirrored

std::string frame_file(const std::string& ds, int n) {
    char name[32];
    std::snprintf(name, sizeof name, "/frames/%06d.png", n);
    return ds + name;
}

// Renders the normal half, appends its mirror image (frames flipped left-right about
// cx = (width-1)/2, so the plate is mirrored about the optical axis) and returns the
// plate truth of all 2 x kHalf frames: the mirrored half's offsets negated.
std::map<int, eval::PlateTruthRow> write_normal_then_mirrored(const std::string& ds, int& ref_row) {
    eval::SynthOptions o;
    auto& cam = o.spec.camera;
    cam.width = 768;
    cam.height = 576;
    cam.cx = 383.5;
    cam.cy = 287.5;
    cam.focal_px = 1700;
    o.spec.heading_deg = 2;  // a heading, so its sign is checked too
    o.spec.drift_mm_per_frame = 0.1;
    o.frames = kHalf;
    o.seed = 9;
    o.row_step = 8;
    o.force = true;
    eval::write_synth_dataset(ds, o);
    const eval::DatasetMeta meta = eval::load_meta(ds);
    ref_row = meta.ref_row;
    const auto truth = eval::load_plate_truth(ds, meta);
    if (!truth) throw std::runtime_error("no plate truth");
    std::map<int, eval::PlateTruthRow> all;
    for (int n = 0; n < kHalf; ++n) {
        const eval::PlateTruthRow& t = truth->frames.at(n);
        all[n] = t;
        eval::PlateTruthRow m = t;
        m.offset_mm = {-t.offset_mm[0], -t.offset_mm[1]};
        m.heading_deg = -t.heading_deg;
        m.curvature_per_m = -t.curvature_per_m;
        all[kHalf + n] = m;
        const cv::Mat f = cv::imread(frame_file(ds, n), cv::IMREAD_GRAYSCALE);
        cv::Mat flipped;
        cv::flip(f, flipped, 1);
        cv::imwrite(frame_file(ds, kHalf + n), flipped);
    }
    // meta.json: twice the frames; the plate truth file no longer covers them all.
    std::ifstream in(ds + "/meta.json");
    nlohmann::json j = nlohmann::json::parse(in);
    in.close();
    j["frames"] = 2 * kHalf;
    j.erase("plate_truth");
    std::ofstream(ds + "/meta.json") << j.dump(2);
    fs::remove(ds + "/plate_truth.csv");
    return all;
}

struct Graded {
    std::vector<double> groove_err, calibration_err, heading_err;
    std::map<int, bool> frames;  // distinct dataset frames graded
};


TEST(SeamtrackdJobs, PlcSwitchesToAMirroredJobAndTheOffsetsFollowTheRightLines) {
    RemoveOnExit data{temp_dir("jobs-data")};
    const std::string ds = data.dir + "/ds";
    int ref_row = 0;
    const auto truth = write_normal_then_mirrored(ds, ref_row);

    // 8 frames/s: each half lasts 2 s, time for the switch and a re-detection.
    std::string yaml = "camera: {frame_rate_hz: 8, loop: true}\n";
    if (!kTimingMeaningful) yaml += "modbus: {stale_limit_ms: 3000}\n";
    yaml += "jobs:\n  - {name: \"mirrored cell\", expected_spacing_mm: 35, line_order: left, torch_row: " +
            std::to_string(ref_row) + "}\n";
    Daemon d("jobs", yaml, {"--camera", "file:" + ds});
    RemoveOnExit daemon_dir{d.dir};
    ASSERT_TRUE(d.wait_http(20s)) << d.proc.log();
    MockPlc plc(d.modbus_port);
    ASSERT_TRUE(wait_for([&] { return plc.connect(); }, 5s));

    {
        const auto r = plc.read_all();
        ASSERT_TRUE(r);
        EXPECT_EQ((*r)[reg::map_version], 2);
        EXPECT_EQ((*r)[reg::cmd_job], 0);
    }

    // An unknown job (2 of 0..1): exception 03, nothing changes.
    EXPECT_EQ(plc.raw({1, 0x06, 0, reg::cmd_job, 0, 2}), MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE);
    {
        const auto r = plc.read_all();
        ASSERT_TRUE(r);
        EXPECT_EQ((*r)[reg::cmd_job], 0);
        EXPECT_EQ((*r)[reg::last_command_error], 3);
    }

    std::map<int, Graded> graded;          // by job
    std::map<int, bool> wrong_job_frames;  // mirrored frames seen valid under job 0
    std::vector<double> wrong_job_groove_err;
    int switches = 0;
    std::uint16_t asked = 0;
    const auto enough = [&] { return graded[0].frames.size() >= 8 && graded[1].frames.size() >= 8 && switches >= 3; };
    const auto end = std::chrono::steady_clock::now() + (kTimingMeaningful ? 50s : 150s);
    for (int polls = 0; polls < 4000 && !enough() && std::chrono::steady_clock::now() < end; ++polls) {
        std::this_thread::sleep_for(20ms);
        const auto r = plc.read_all();
        ASSERT_TRUE(r);
        const int n = static_cast<int>(u32(*r, reg::frame_id) % (2 * kHalf));
        const bool mirrored_frame = n >= kHalf;
        const std::uint16_t job = (*r)[reg::active_job];
        // The PLC loads the job for the plate it knows comes next: at the start of each half.
        // Not on the first pass: job 0 sees the mirrored half once, to show what it would steer by.
        const bool first_pass = u32(*r, reg::frame_id) < 2u * kHalf;
        const std::uint16_t want = mirrored_frame ? 1 : 0;
        if (!first_pass && want != asked && (n % kHalf) < kHalf / 2) {
            ASSERT_EQ(plc.write(reg::cmd_job, want), 1);
            asked = want;
            ++switches;
        }
        if (!bit(*r, sb::valid)) continue;
        if ((job == 1) != mirrored_frame) {
            // The wrong job for this plate (before the switch took effect): what it would steer by.
            if (job == 0 && !wrong_job_frames.count(n)) {
                wrong_job_frames[n] = true;
                wrong_job_groove_err.push_back(
                    std::abs(i32(*r, reg::groove_offset_um) / 1000.0 - truth.at(n).offset_mm[1]));
            }
            continue;
        }
        Graded& g = graded[job];
        if (g.frames.count(n)) continue;
        const eval::PlateTruthRow& t = truth.at(n);
        g.frames[n] = true;
        g.groove_err.push_back(std::abs(i32(*r, reg::groove_offset_um) / 1000.0 - t.offset_mm[1]));
        g.calibration_err.push_back(std::abs(i32(*r, reg::calibration_offset_um) / 1000.0 - t.offset_mm[0]));
        g.heading_err.push_back(std::abs(i32(*r, reg::heading_cdeg) / 100.0 - t.heading_deg));
        // Spacing stays the distance between the lines.
        EXPECT_NEAR(i32(*r, reg::spacing_um) / 1000.0, std::abs(t.offset_mm[1] - t.offset_mm[0]), 0.3) << n;
    }
    // /status names the active job.
    const auto st = fetch_status(d.http_port);
    ASSERT_TRUE(st && st->is_object());
    ASSERT_TRUE(st->contains("job"));
    const int job_now = (*st)["job"]["number"].get<int>();
    EXPECT_EQ((*st)["job"]["name"].get<std::string>(), job_now == 1 ? "mirrored cell" : "default");
    EXPECT_EQ((*st)["job"]["mirrored"].get<bool>(), job_now == 1);

    const auto stopped = d.proc.stop(SIGTERM, 10s);
    ASSERT_TRUE(stopped) << d.proc.log();
    EXPECT_EQ(WEXITSTATUS(*stopped), 0) << d.proc.log();
    EXPECT_NE(d.proc.log().find("job 1 \"mirrored cell\" loaded by the PLC"), std::string::npos) << d.proc.log();

    ASSERT_GE(switches, 3);
    if (!wrong_job_groove_err.empty())
        std::printf("job 0 on mirrored frames (before the switch took effect): %zu valid, groove |err| p50 %.1f mm\n",
                    wrong_job_groove_err.size(), median(wrong_job_groove_err));
    for (int job : {0, 1}) {
        const Graded& g = graded[job];
        SCOPED_TRACE(testing::Message() << "job " << job);
        ASSERT_GE(g.frames.size(), 8u) << d.proc.log();
        EXPECT_LE(median(g.groove_err), 0.15);
        EXPECT_LE(median(g.calibration_err), 0.15);
        EXPECT_LE(max_of(g.groove_err), 1.0);
        EXPECT_LE(max_of(g.calibration_err), 1.0);
        EXPECT_LE(median(g.heading_err), 0.3);
        std::printf(
            "job %d (%s): %zu frames, groove |err| p50 %.3f max %.3f mm, calibration p50 %.3f max %.3f mm, "
            "heading p50 %.3f deg\n",
            job, job ? "mirrored" : "normal", g.frames.size(), median(g.groove_err), max_of(g.groove_err),
            median(g.calibration_err), max_of(g.calibration_err), median(g.heading_err));
    }
}

}  // namespace
