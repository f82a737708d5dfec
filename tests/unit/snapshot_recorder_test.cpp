// SnapshotRecorder: which results become files, how many are kept, and what a
// write that cannot happen (folder under a regular file) does: counted, no
// partial file, the next good folder works again.
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <thread>

#include <opencv2/imgcodecs.hpp>

#include "service/daemon/snapshot_recorder.hpp"
#include "tests/support/temp_dir.hpp"

using namespace seamtrack::service;
using namespace std::chrono_literals;
namespace fs = std::filesystem;

namespace {

std::shared_ptr<const SnapshotData> frame(std::uint64_t sequence) {
    auto s = std::make_shared<SnapshotData>();
    s->gray = cv::Mat(96, 128, CV_8UC1, cv::Scalar(90));
    s->published.sequence = sequence;
    s->published.found = true;
    s->published.camera_connected = true;
    return s;
}

// This test's own folder (removed at its end, also when it fails) and a
// configuration that writes into it.
struct RecorderFolder {
    seamtrack::test::TempDir dir{"seamtrack-rec"};
    RecordingConfig config() const {
        RecordingConfig c;
        c.dir = dir.path.string();
        return c;
    }
};

std::vector<std::string> files(const fs::path& d) {
    std::vector<std::string> out;
    std::error_code ec;
    for (fs::directory_iterator it(d, ec), end; !ec && it != end; it.increment(ec))
        out.push_back(it->path().filename().string());
    std::sort(out.begin(), out.end());
    return out;
}

// Waits (bounded) until the recorder has settled `n` attempts.
RecorderStats wait_attempts(const SnapshotRecorder& r, std::uint64_t n) {
    const auto end = std::chrono::steady_clock::now() + 5s;
    RecorderStats s = r.stats();
    while (s.written + s.failed < n && std::chrono::steady_clock::now() < end) {
        std::this_thread::sleep_for(5ms);
        s = r.stats();
    }
    return s;
}

}  // namespace

TEST(SnapshotRecorder, OffWritesNothing) {
    SnapshotRecorder r(RecordingConfig{}, 80);
    r.start();
    const auto t = std::chrono::steady_clock::now();
    r.observe(frame(1), true, t);
    r.observe(frame(2), false, t + 10ms);
    std::this_thread::sleep_for(50ms);
    const RecorderStats s = r.stats();
    EXPECT_FALSE(s.enabled);
    EXPECT_EQ(s.written + s.failed + s.skipped, 0u);
}

TEST(SnapshotRecorder, TheFrameThatTurnedInvalidIsWrittenOncePerInterval) {
    const RecorderFolder folder;
    const fs::path& d = folder.dir.path;
    RecordingConfig c = folder.config();
    c.min_interval = 1000ms;
    SnapshotRecorder r(c, 80);
    r.start();
    const auto t = std::chrono::steady_clock::now() + 1h;  // far from the zero-initialised "last"
    r.observe(frame(1), true, t);
    r.observe(frame(2), true, t + 10ms);
    r.observe(frame(3), false, t + 20ms);   // valid -> not valid: written
    r.observe(frame(4), false, t + 30ms);   // still not valid: nothing
    RecorderStats s = wait_attempts(r, 1);
    r.observe(frame(5), true, t + 40ms);
    r.observe(frame(6), false, t + 50ms);   // again, but within min_interval: skipped
    r.observe(frame(7), true, t + 1100ms);
    r.observe(frame(8), false, t + 1200ms); // after the interval: written
    s = wait_attempts(r, 2);
    EXPECT_EQ(s.written, 2u);
    EXPECT_EQ(s.failed, 0u);
    EXPECT_EQ(s.skipped, 1u);
    EXPECT_TRUE(s.ok);
    const auto names = files(d);
    ASSERT_EQ(names.size(), 2u);
    EXPECT_NE(names[0].find("-seq0000000003-invalid.jpg"), std::string::npos) << names[0];
    EXPECT_NE(names[1].find("-seq0000000008-invalid.jpg"), std::string::npos) << names[1];
    EXPECT_EQ(s.last_file, names[1]);
    const cv::Mat img = cv::imread((d / names[0]).string());
    EXPECT_FALSE(img.empty()) << "not a decodable JPEG";
}

TEST(SnapshotRecorder, PeriodicFilesAreCappedAtKeepNewestFirst) {
    const RecorderFolder folder;
    const fs::path& d = folder.dir.path;
    RecordingConfig c = folder.config();
    c.on_invalid = false;
    c.every = 100ms;
    c.keep = 3;
    SnapshotRecorder r(c, 80);
    r.start();
    auto t = std::chrono::steady_clock::now() + 1h;
    for (std::uint64_t i = 1; i <= 6; ++i) {
        r.observe(frame(i), true, t);
        wait_attempts(r, i);
        t += 150ms;
        std::this_thread::sleep_for(2ms);  // distinct file times
    }
    const RecorderStats s = r.stats();
    EXPECT_EQ(s.written, 6u);
    const auto names = files(d);
    ASSERT_EQ(names.size(), 3u);
    EXPECT_NE(names[0].find("seq0000000004-periodic"), std::string::npos) << names[0];
    EXPECT_NE(names[2].find("seq0000000006-periodic"), std::string::npos) << names[2];
}

TEST(SnapshotRecorder, AnUnwritableFolderIsCountedAndLeavesNothingThenAGoodOneWorks) {
    const seamtrack::test::TempDir folder("seamtrack-rec");
    const fs::path& base = folder.path;
    std::ofstream(base / "plain-file") << "not a folder";
    RecordingConfig c;
    c.dir = (base / "plain-file" / "snapshots").string();  // ENOTDIR, even for root
    c.on_invalid = false;
    c.every = 100ms;
    SnapshotRecorder r(c, 80);
    r.start();
    auto t = std::chrono::steady_clock::now() + 1h;
    r.observe(frame(1), true, t);
    RecorderStats s = wait_attempts(r, 1);
    EXPECT_EQ(s.failed, 1u);
    EXPECT_EQ(s.written, 0u);
    EXPECT_FALSE(s.ok);
    EXPECT_NE(s.last_error.find("plain-file"), std::string::npos) << s.last_error;
    r.observe(frame(2), true, t += 150ms);
    s = wait_attempts(r, 2);
    EXPECT_EQ(s.failed, 2u);

    c.dir = (base / "good").string();
    r.reconfigure(c, 80);
    EXPECT_TRUE(r.stats().ok) << "a new folder starts afresh";
    r.observe(frame(3), true, t += 150ms);
    s = wait_attempts(r, 3);
    EXPECT_EQ(s.written, 1u);
    EXPECT_TRUE(s.ok);
    EXPECT_EQ(files(base / "good").size(), 1u);
    for (const auto& n : files(base / "good")) EXPECT_EQ(n.find(".tmp"), std::string::npos) << n;
}

TEST(SnapshotRecorder, StopWithAPendingWriteIsPromptAndIdempotent) {
    const RecorderFolder folder;
    RecordingConfig c = folder.config();
    c.every = 100ms;
    SnapshotRecorder r(c, 80);
    r.start();
    r.observe(frame(1), true, std::chrono::steady_clock::now() + 1h);
    const auto t0 = std::chrono::steady_clock::now();
    r.stop();
    r.stop();
    EXPECT_LT(std::chrono::steady_clock::now() - t0, 2s);
    r.observe(frame(2), true, std::chrono::steady_clock::now() + 2h);  // after stop: ignored, no crash
}
