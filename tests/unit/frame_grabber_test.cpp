// grab_frames (service/sources/frame_grabber.hpp), what `seamtrack calibrate
// --grab` takes its views with: the schedule on a paced file source, and each
// refusal (camera not opened, no frame in time, wrong size or format, a frame
// the source rejected, a source that ends first or cannot start) as one line
// naming the camera. No camera, no network: a file source and a stub source.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "service/sources/file_source.hpp"
#include "service/sources/frame_grabber.hpp"
#include "tests/support/one_line_refusal.hpp"
#include "tests/support/temp_dir.hpp"

using namespace seamtrack::service;
using namespace std::chrono_literals;
namespace fs = std::filesystem;

namespace {

// A source that reports the given stats and hands out `frames` in a loop, one every `period`.
class StubSource : public FrameSource {
public:
    SourceStats initial;
    std::vector<cv::Mat> frames;
    std::chrono::milliseconds period{10};
    std::chrono::milliseconds reject_after{0};  // > 0: then one rejected frame with last_error "bad buffer"
    bool started = false, stopped = false;

    ~StubSource() override { stop(); }
    void start(Sink sink) override {
        started = true;
        {
            std::lock_guard lk(mu_);
            stats_ = initial;
        }
        thread_ = std::thread([this, sink = std::move(sink)] {
            const auto t0 = std::chrono::steady_clock::now();
            for (std::size_t k = 0; !stop_.load(); ++k) {
                std::this_thread::sleep_for(period);
                if (reject_after.count() > 0 && std::chrono::steady_clock::now() - t0 >= reject_after) {
                    std::lock_guard lk(mu_);
                    if (stats_.rejected_frames == initial.rejected_frames) {
                        ++stats_.rejected_frames;
                        stats_.last_error = "bad buffer";
                    }
                }
                if (frames.empty()) continue;
                Frame f;
                f.gray = frames[k % frames.size()].clone();
                f.sequence = k + 1;
                f.capture_time = std::chrono::steady_clock::now();
                sink(std::move(f));
            }
        });
    }
    void stop() override {
        stop_ = true;
        if (thread_.joinable()) thread_.join();
        stopped = started;
    }
    SourceStats stats() const override {
        std::lock_guard lk(mu_);
        return stats_;
    }

private:
    mutable std::mutex mu_;
    SourceStats stats_;
    std::thread thread_;
    std::atomic<bool> stop_{false};
};

SourceStats streaming() {
    SourceStats s;
    s.state = SourceState::kStreaming;
    s.connected = true;
    return s;
}

GrabOptions stub_options(std::size_t count) {
    GrabOptions o;
    o.count = count;
    o.interval = 0ms;
    o.timeout = 1000ms;
    o.camera = "stub";
    return o;
}

// The refusal's message; a test failure when grab_frames does not refuse.
std::string refusal(FrameSource& source, const GrabOptions& o) {
    return seamtrack::test::one_line_refusal<GrabRefused>([&] { grab_frames(source, o); });
}

}  // namespace

// 8 views, each 4 frames of a folder played at 20 Hz (a view lasts 200 ms):
// with a 200 ms interval frame k is the first frame of view k, the first one
// at once, whatever the callback's time (it saves a PNG here).
TEST(FrameGrabber, TakesTheFirstFrameThenOneEveryIntervalOnAnAbsoluteSchedule) {
    seamtrack::test::TempDir tmp("seamtrack_grabber");
    const int repeat = 4, views = 8;
    for (int i = 0; i < views * repeat; ++i) {
        char name[32];
        std::snprintf(name, sizeof name, "%03d.png", i);
        ASSERT_TRUE(
            cv::imwrite((tmp.path / name).string(), cv::Mat(48, 64, CV_8UC1, cv::Scalar(20 + 25 * (i / repeat)))));
    }
    FileSource source({tmp.path.string(), 20.0, true});
    GrabOptions o;
    o.count = views;
    o.interval = 200ms;
    o.timeout = 2000ms;
    o.width = 64, o.height = 48;
    o.camera = "file:" + tmp.path.string();
    std::vector<std::size_t> seen;
    o.on_frame = [&](std::size_t i, const Frame& f) {
        seen.push_back(i);
        ASSERT_TRUE(cv::imwrite((tmp.path / ("grab" + std::to_string(i) + ".pgm")).string(), f.gray));
    };
    const auto t0 = std::chrono::steady_clock::now();
    const std::vector<Frame> frames = grab_frames(source, o);
    const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    ASSERT_EQ(frames.size(), static_cast<std::size_t>(views));
    EXPECT_EQ(seen, (std::vector<std::size_t>{0, 1, 2, 3, 4, 5, 6, 7}));
    EXPECT_EQ(frames[0].camera_frame_id, 0u) << "the first frame at once";
    int exact = 0;
    for (int k = 0; k < views; ++k) {
        const int view = (static_cast<int>(frames[static_cast<std::size_t>(k)].gray.at<std::uint8_t>(0, 0)) - 20) / 25;
        std::printf("grab %d: frame %llu, view %d\n", k,
                    static_cast<unsigned long long>(frames[static_cast<std::size_t>(k)].camera_frame_id), view);
        EXPECT_NEAR(view, k, 1) << "grab " << k;  // a stall of the file source's thread may shift one
        exact += view == k ? 1 : 0;
        if (k > 0) {
            EXPECT_GE(frames[static_cast<std::size_t>(k)].capture_time - frames[0].capture_time, 200ms * k - 1ms);
        }
    }
    EXPECT_GE(exact, views - 1);
    EXPECT_LT(took, 7 * 0.2 + 1.5);
    EXPECT_EQ(source.stats().state, SourceState::kStopped) << "stopped after the grab";
}

TEST(FrameGrabber, RefusesACameraThatCannotBeOpenedWithItsReason) {
    StubSource s;
    s.initial.state = SourceState::kConnecting;
    s.initial.connect_failures = 1;
    s.initial.last_error = "cannot open camera 10.9.8.7: no answer to GVCP discovery";
    GrabOptions o = stub_options(5);
    o.camera = "10.9.8.7";
    o.open_hint = "(is it on?)";
    const auto t0 = std::chrono::steady_clock::now();
    EXPECT_EQ(refusal(s, o), "cannot open camera 10.9.8.7: no answer to GVCP discovery (is it on?)");
    EXPECT_LT(std::chrono::steady_clock::now() - t0, 500ms) << "at the first failed attempt, not at the timeout";
    EXPECT_TRUE(s.stopped);
}

TEST(FrameGrabber, RefusesWhenNoFrameArrivesWithinTheTimeout) {
    StubSource s;
    s.initial = streaming();
    s.initial.last_error = "buffer timeout";
    GrabOptions o = stub_options(5);
    o.timeout = 300ms;
    const auto t0 = std::chrono::steady_clock::now();
    const std::string m = refusal(s, o);
    const auto took = std::chrono::steady_clock::now() - t0;
    EXPECT_EQ(m,
              "no frame from camera stub within 300 ms (0 of 5 grabbed, state streaming, last error: buffer timeout)");
    EXPECT_GE(took, 300ms);
    EXPECT_LT(took, 1500ms);
    EXPECT_TRUE(s.stopped);
}

TEST(FrameGrabber, RefusesAFrameOfTheWrongSizeOrFormat) {
    {
        StubSource s;
        s.initial = streaming();
        s.frames = {cv::Mat(480, 640, CV_8UC1, cv::Scalar(1))};
        GrabOptions o = stub_options(5);
        o.width = 768, o.height = 576;
        o.size_hint = "(geometry)";
        EXPECT_EQ(refusal(s, o), "frame 1 from camera stub is 640x480, expected 768x576 8-bit grey (geometry)");
    }
    {
        StubSource s;
        s.initial = streaming();
        s.frames = {cv::Mat(576, 768, CV_8UC3, cv::Scalar(1, 2, 3))};
        GrabOptions o = stub_options(5);
        o.width = 768, o.height = 576;
        EXPECT_EQ(refusal(s, o), "frame 1 from camera stub is 768x576, not 8-bit grey, expected 768x576 8-bit grey");
    }
}

TEST(FrameGrabber, RefusesAFrameTheSourceRejected) {
    StubSource s;
    s.initial = streaming();
    s.reject_after = 30ms;  // and no good frame: a camera sending the wrong size, which the source drops
    EXPECT_EQ(refusal(s, stub_options(5)), "camera stub sent a frame that cannot be used: bad buffer");
}

TEST(FrameGrabber, RefusesAFileSourceThatEndsFirstOrCannotStart) {
    seamtrack::test::TempDir tmp("seamtrack_grabber");
    for (int i = 0; i < 3; ++i)
        ASSERT_TRUE(
            cv::imwrite((tmp.path / (std::to_string(i) + ".png")).string(), cv::Mat(8, 8, CV_8UC1, cv::Scalar(i))));
    {
        FileSource source({tmp.path.string(), 10.0, false});
        GrabOptions o = stub_options(5);
        o.camera = "file:" + tmp.path.string();
        const std::string m = refusal(source, o);
        EXPECT_EQ(m, "camera " + o.camera +
                         " ended after 3 of the 5 frames wanted (a file: source plays once when "
                         "camera.loop is false)");
    }
    {
        FileSource source({(tmp.path / "none").string(), 50.0, false});
        GrabOptions o = stub_options(5);
        o.camera = "file:" + (tmp.path / "none").string();
        const std::string m = refusal(source, o);
        EXPECT_EQ(m.rfind("cannot open camera " + o.camera + ": file source: no such file or folder", 0), 0u) << m;
    }
}
