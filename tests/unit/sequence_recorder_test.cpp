// SequenceRecorder (recordings in the dataset format): the pre-trigger ring is
// bounded in MB and in seconds, a recording holds the ring and the frames up to
// its end, the newest sequences_keep are kept, a recording larger than
// sequences_max_mb is given up with nothing left behind; and the format pieces
// (results.csv, engine_state.json, the tar archive) read back what was written.
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <thread>

#include <opencv2/core.hpp>

#include "clock/fake_clock.hpp"
#include "dataset/recording.hpp"
#include "service/daemon/sequence_recorder.hpp"
#include "service/daemon/tar_archive.hpp"
#include "service/daemon/write_policy.hpp"
#include "tests/support/temp_dir.hpp"

using namespace seamtrack::service;
using namespace std::chrono_literals;
namespace fs = std::filesystem;

namespace {

constexpr std::size_t kMiB = 1024 * 1024;

// A 640x480 frame (307 kB) captured at `t`; noisy frames encode to large PNGs.
std::shared_ptr<const SnapshotData> frame(std::uint64_t sequence, seamtrack::SteadyTime t, bool noisy = false) {
    auto s = std::make_shared<SnapshotData>();
    s->gray = cv::Mat(480, 640, CV_8UC1, cv::Scalar(90));
    if (noisy) cv::randu(s->gray, 0, 255);
    s->published.sequence = sequence;
    s->published.capture_time = t;
    s->published.found = true;
    s->result.found = true;
    s->result.mode = seamtrack::vision::EngineMode::kTracking;
    s->result.torch_row = 479;
    s->engine_frame_id = sequence;
    s->engine_before = std::make_shared<seamtrack::vision::EngineState>();
    return s;
}

RecordingContext context() {
    RecordingContext c;
    c.camera = seamtrack::vision::CameraGeometry{1700.0, 319.5, 239.5, 260.0, 0.0, 640, 480};
    c.detector.camera = c.camera;
    c.config = {{"engine.seed", "1"}};
    return c;
}

struct Folder {
    seamtrack::test::TempDir dir{"seamtrack-seq"};
    RecordingConfig config() const {
        RecordingConfig c;
        c.sequences_dir = dir.path.string();
        return c;
    }
};

SequenceRecorderStats wait_settled(const SequenceRecorder& r, std::uint64_t n) {
    const auto end = std::chrono::steady_clock::now() + 10s;
    SequenceRecorderStats s = r.stats();
    while (s.written + s.failed < n && std::chrono::steady_clock::now() < end) {
        std::this_thread::sleep_for(5ms);
        s = r.stats();
    }
    return s;
}

std::vector<std::string> entries(const fs::path& d) {
    std::vector<std::string> out;
    std::error_code ec;
    for (fs::directory_iterator it(d, ec), end; !ec && it != end; it.increment(ec))
        out.push_back(it->path().filename().string());
    std::sort(out.begin(), out.end());
    return out;
}

}  // namespace

TEST(SequenceRecorder, PretriggerRingStaysWithinItsMegabytes) {
    Folder f;
    RecordingConfig cfg = f.config();
    cfg.pretrigger_mb = 1;
    cfg.pretrigger_s = 60;
    auto clock = std::make_shared<seamtrack::FakeClock>();
    SequenceRecorder r(cfg, context(), clock);
    const std::size_t one = SequenceRecorder::entry_bytes(*frame(1, clock->now()));
    for (std::uint64_t i = 1; i <= 20; ++i) {
        clock->advance(10ms);
        r.observe(frame(i, clock->now()), true);
        EXPECT_LE(r.stats().ring_bytes, 1 * kMiB) << i;
    }
    EXPECT_EQ(r.stats().ring_frames, kMiB / one);  // as many whole frames as fit
    cfg.pretrigger_mb = 0;                         // no pre-trigger at all
    r.reconfigure(cfg);
    r.observe(frame(21, clock->now()), true);
    EXPECT_EQ(r.stats().ring_frames, 0u);
    EXPECT_EQ(r.stats().ring_bytes, 0u);
}

TEST(SequenceRecorder, PretriggerRingStaysWithinItsSeconds) {
    Folder f;
    RecordingConfig cfg = f.config();
    cfg.pretrigger_mb = 64;
    cfg.pretrigger_s = 0.5;
    auto clock = std::make_shared<seamtrack::FakeClock>();
    SequenceRecorder r(cfg, context(), clock);
    for (std::uint64_t i = 1; i <= 30; ++i) {
        clock->advance(100ms);
        r.observe(frame(i, clock->now()), true);
    }
    EXPECT_EQ(r.stats().ring_frames, 6u);  // 0.5 s at 10 frames/s, both ends included
    EXPECT_LE(r.stats().ring_seconds, 0.5 + 1e-9);
}

TEST(SequenceRecorder, ARecordingHoldsTheRingAndTheFramesUntilItsEnd) {
    Folder f;
    RecordingConfig cfg = f.config();
    cfg.pretrigger_s = 0.25;
    auto clock = std::make_shared<seamtrack::FakeClock>();
    SequenceRecorder r(cfg, context(), clock);
    r.start();
    std::uint64_t seq = 0;
    for (int i = 0; i < 10; ++i) {
        clock->advance(100ms);
        r.observe(frame(++seq, clock->now()), true);
    }
    std::string name;
    ASSERT_EQ(r.trigger(0.35, "manual", name), 202) << name;
    std::string again;
    EXPECT_EQ(r.trigger(1, "manual", again), 409);  // one at a time
    for (int i = 0; i < 6; ++i) {
        clock->advance(100ms);
        r.observe(frame(++seq, clock->now()), i % 2 == 0);
    }
    const SequenceRecorderStats s = wait_settled(r, 1);
    ASSERT_EQ(s.written, 1u) << s.last_error;
    EXPECT_EQ(s.refused, 1u);
    const fs::path rec = f.dir.path / name;
    const auto meta = seamtrack::eval::load_meta(rec);
    EXPECT_EQ(meta.frames, 3 + 3);  // 3 ring frames (0.25 s) + 3 within 0.35 s after the trigger
    const auto rows = seamtrack::eval::load_results(rec, meta);
    EXPECT_EQ(rows.front().sequence, 8u);
    EXPECT_EQ(rows.back().sequence, 13u);
    EXPECT_TRUE(fs::is_regular_file(rec / "engine_state.json"));
    EXPECT_TRUE(fs::is_regular_file(rec / "predictions.csv"));
    seamtrack::eval::check_frame_files(rec, meta);
    ASSERT_EQ(r.list().size(), 1u);
    EXPECT_EQ(r.list()[0].frames, 6);
    EXPECT_EQ(r.find(name), rec);
    EXPECT_FALSE(r.find("../" + name).has_value());
    EXPECT_FALSE(r.find("rec-nope").has_value());
    EXPECT_EQ(r.trigger(0, "manual", again), 400);
    EXPECT_EQ(r.trigger(cfg.max_seconds + 1, "manual", again), 400);
}

TEST(SequenceRecorder, KeepsTheNewestRecordingsOnly) {
    Folder f;
    RecordingConfig cfg = f.config();
    cfg.pretrigger_mb = 0;
    cfg.sequences_keep = 2;
    auto clock = std::make_shared<seamtrack::FakeClock>();
    SequenceRecorder r(cfg, context(), clock);
    r.start();
    std::uint64_t seq = 0;
    std::vector<std::string> names;
    for (int k = 0; k < 4; ++k) {
        std::string name;
        ASSERT_EQ(r.trigger(0.15, "manual", name), 202);
        names.push_back(name);
        for (int i = 0; i < 3; ++i) {
            clock->advance(100ms);
            r.observe(frame(++seq, clock->now()), true);
        }
        ASSERT_EQ(wait_settled(r, static_cast<std::uint64_t>(k + 1)).written, static_cast<std::uint64_t>(k + 1));
        std::this_thread::sleep_for(2ms);  // names differ by their millisecond as well as their sequence
    }
    EXPECT_EQ(entries(f.dir.path), (std::vector<std::string>{names[2], names[3]}));
}

TEST(SequenceRecorder, ARecordingBeyondTheDiskLimitIsGivenUpWithNothingLeft) {
    Folder f;
    RecordingConfig cfg = f.config();
    cfg.pretrigger_mb = 0;
    cfg.sequences_max_mb = 1;  // a noisy 640x480 PNG is about 300 kB: the 4th frame is over
    auto clock = std::make_shared<seamtrack::FakeClock>();
    SequenceRecorder r(cfg, context(), clock);
    r.start();
    std::string name;
    ASSERT_EQ(r.trigger(2, "manual", name), 202);
    std::uint64_t seq = 0;
    for (int i = 0; i < 10; ++i) {
        clock->advance(100ms);
        r.observe(frame(++seq, clock->now(), true), true);
    }
    clock->advance(3s);
    r.observe(frame(++seq, clock->now(), true), true);
    const SequenceRecorderStats s = wait_settled(r, 1);
    EXPECT_EQ(s.failed, 1u);
    EXPECT_FALSE(s.ok);
    EXPECT_NE(s.last_error.find("sequences_max_mb"), std::string::npos) << s.last_error;
    EXPECT_TRUE(entries(f.dir.path).empty()) << "a partial recording stayed";
}

TEST(SequenceRecorder, OffRefusesATrigger) {
    SequenceRecorder r(RecordingConfig{}, context());
    std::string why;
    EXPECT_EQ(r.trigger(1, "manual", why), 503);
    EXPECT_EQ(r.stats().refused, 1u);
    EXPECT_FALSE(r.wants_engine_state());
}

TEST(WritePolicy, OffByDefaultThenAllowListThenRateLimit) {
    const seamtrack::SteadyTime t0 = seamtrack::SteadyTime{} + 1h;
    WritePolicy off(WritePolicyConfig{});
    EXPECT_EQ(off.check("127.0.0.1", t0), WriteVerdict::kDisabled);
    EXPECT_EQ(http_status(WriteVerdict::kDisabled), 403);
    WritePolicy p(WritePolicyConfig{true, {"127.0.0.1"}, 2000ms});
    EXPECT_EQ(p.check("10.0.0.7", t0), WriteVerdict::kAddressRefused);
    EXPECT_EQ(http_status(WriteVerdict::kAddressRefused), 403);
    EXPECT_EQ(p.check("127.0.0.1", t0), WriteVerdict::kAllowed);
    EXPECT_EQ(p.check("127.0.0.1", t0 + 1999ms), WriteVerdict::kRateLimited);
    EXPECT_EQ(http_status(WriteVerdict::kRateLimited), 429);
    EXPECT_EQ(p.check("10.0.0.7", t0 + 2500ms), WriteVerdict::kAddressRefused);  // refused: no slot used
    EXPECT_EQ(p.check("127.0.0.1", t0 + 2000ms), WriteVerdict::kAllowed);
    WritePolicy everyone(WritePolicyConfig{true, {}, 0ms});
    EXPECT_EQ(everyone.check("10.0.0.7", t0), WriteVerdict::kAllowed);
    EXPECT_EQ(everyone.check("10.0.0.8", t0), WriteVerdict::kAllowed);
}

TEST(RecordingFormat, ResultsAndEngineStateReadBackExactly) {
    seamtrack::eval::RecordedResult r;
    r.frame = 0;
    r.sequence = 123;
    r.camera_frame_id = 77;
    r.engine_frame_id = 124;
    r.capture_time_s = 3601.000123456789;
    r.travel_mm = -1;
    r.mode = "tracking";
    r.offset_mm = {-17.000123456789012, 18.1};
    r.spacing_mm = 35.1;
    r.confidence = {0.97, 0.5};
    r.found = true;
    r.valid = true;
    r.x = {std::vector<double>{1.5, NAN}, std::vector<double>{2.25, 3.0 / 7.0}};
    const std::string text = seamtrack::eval::results_header({0, 16}) + "\n" + seamtrack::eval::format_result_row(r) + "\n";
    const auto back = seamtrack::eval::parse_results(text, "results.csv", 2);
    ASSERT_EQ(back.size(), 1u);
    EXPECT_EQ(back[0].sequence, 123u);
    EXPECT_EQ(back[0].engine_frame_id, 124u);
    EXPECT_EQ(back[0].offset_mm[0], r.offset_mm[0]);
    EXPECT_EQ(back[0].capture_time_s, r.capture_time_s);
    EXPECT_EQ(back[0].mode, "tracking");
    EXPECT_TRUE(std::isnan(back[0].x[0][1]));
    EXPECT_EQ(back[0].x[1][1], 3.0 / 7.0);
    EXPECT_THROW(seamtrack::eval::parse_results(text, "results.csv", 3), seamtrack::eval::DatasetError);

    seamtrack::vision::EngineState s;
    s.mode = seamtrack::vision::EngineMode::kLost;
    s.poor = 3;
    s.lik_ref = -0.1;
    s.rng = {1, 2, 0xffffffffffffffffull, 4};
    s.tracker = {96, 1.0 / 3.0, -0.0, INFINITY, NAN};
    s.stats.frames = 42;
    const auto t = seamtrack::eval::parse_engine_state(seamtrack::eval::format_engine_state(s), "s.json");
    EXPECT_EQ(t.mode, s.mode);
    EXPECT_EQ(t.poor, 3);
    EXPECT_EQ(t.lik_ref, -0.1);
    EXPECT_EQ(t.rng, s.rng);
    EXPECT_EQ(t.stats.frames, 42u);
    ASSERT_EQ(t.tracker.size(), 5u);
    EXPECT_EQ(t.tracker[1], 1.0 / 3.0);
    EXPECT_TRUE(std::signbit(t.tracker[2]));
    EXPECT_TRUE(std::isinf(t.tracker[3]));
    EXPECT_TRUE(std::isnan(t.tracker[4]));
    EXPECT_FALSE(t.pending_valid);  // none written, none read

    // An acquiring engine's unsure pair, waiting for its repeat, travels bit for bit.
    s.mode = seamtrack::vision::EngineMode::kDetecting;
    s.pending_valid = true;
    s.pending.y0 = 287.5;
    s.pending.eps = 1.0 / 3.0;
    s.pending.a = {101.25, -0.0};
    s.pending.k = -1e-7;
    s.pending_supported = true;
    s.pending_run = 1;
    const auto u = seamtrack::eval::parse_engine_state(seamtrack::eval::format_engine_state(s), "s.json");
    ASSERT_TRUE(u.pending_valid);
    EXPECT_EQ(u.pending.y0, 287.5);
    EXPECT_EQ(u.pending.eps, 1.0 / 3.0);
    EXPECT_EQ(u.pending.a[0], 101.25);
    EXPECT_TRUE(std::signbit(u.pending.a[1]));
    EXPECT_EQ(u.pending.k, -1e-7);
    EXPECT_TRUE(u.pending_supported);
    EXPECT_EQ(u.pending_run, 1);
    EXPECT_EQ(u.rival_run, 0);  // none written, none read

    // A tracking engine's refused detection, repeating, travels bit for bit too.
    s.mode = seamtrack::vision::EngineMode::kTracking;
    s.rival_run = 2;
    s.rival_off = {-231.125, 1.0 / 7.0};
    const auto v = seamtrack::eval::parse_engine_state(seamtrack::eval::format_engine_state(s), "s.json");
    EXPECT_EQ(v.rival_run, 2);
    EXPECT_EQ(v.rival_off[0], -231.125);
    EXPECT_EQ(v.rival_off[1], 1.0 / 7.0);
}

TEST(TarArchive, TarListsAndExtractsTheFolder) {
    seamtrack::test::TempDir d("seamtrack-tar");
    const fs::path src = d.path / "rec-x";
    fs::create_directories(src / "frames");
    std::ofstream(src / "meta.json") << "{}\n";
    std::ofstream(src / "frames" / "000000.png") << std::string(1000, 'p');
    std::string tar, err;
    ASSERT_TRUE(tar_folder(src, "rec-x", tar, err)) << err;
    EXPECT_EQ(tar.size() % 512, 0u);
    std::ofstream(d.path / "a.tar", std::ios::binary) << tar;
    fs::create_directories(d.path / "out");
    const std::string cmd = "tar -xf " + (d.path / "a.tar").string() + " -C " + (d.path / "out").string();
    ASSERT_EQ(std::system(cmd.c_str()), 0);
    EXPECT_EQ(fs::file_size(d.path / "out" / "rec-x" / "frames" / "000000.png"), 1000u);
    EXPECT_TRUE(fs::is_regular_file(d.path / "out" / "rec-x" / "meta.json"));
}

TEST(SequenceRecorder, RecordsAroundAValidToInvalidTransitionWhenAskedTo) {
    EXPECT_FALSE(RecordingConfig{}.sequence_on_invalid);  // off by default
    Folder f;
    RecordingConfig cfg = f.config();
    cfg.pretrigger_s = 0.3;
    cfg.sequence_on_invalid = true;
    cfg.sequence_after_s = 0.2;
    auto clock = std::make_shared<seamtrack::FakeClock>();
    SequenceRecorder r(cfg, context(), clock);
    r.start();
    std::uint64_t seq = 0;
    for (int i = 0; i < 12; ++i) {
        clock->advance(100ms);
        r.observe(frame(++seq, clock->now()), i < 8);  // frame 9 is the first not valid
    }
    const SequenceRecorderStats s = wait_settled(r, 1);
    ASSERT_EQ(s.written, 1u) << s.last_error;
    const auto list = r.list();
    ASSERT_EQ(list.size(), 1u);
    EXPECT_EQ(list[0].trigger, "invalid");
    const fs::path rec = f.dir.path / list[0].name;
    const auto rows = seamtrack::eval::load_results(rec, seamtrack::eval::load_meta(rec));
    ASSERT_EQ(rows.size(), 6u);  // 0.3 s before and including the transition, 0.2 s after it
    EXPECT_EQ(rows.front().sequence, 6u);
    EXPECT_TRUE(rows[2].valid);
    EXPECT_FALSE(rows[3].valid);
    EXPECT_EQ(rows[3].sequence, 9u);
    EXPECT_EQ(rows.back().sequence, 11u);
}
