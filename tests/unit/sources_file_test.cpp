// FileSource: dataset folder, image folder (with a corrupt and a wrong-size
// file), video, bad paths, pacing, stop().
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <thread>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "dataset/dataset.hpp"
#include "service/sources/file_source.hpp"
#include "tests/support/temp_dir.hpp"

namespace fs = std::filesystem;
using namespace seamtrack::service;
using namespace std::chrono_literals;

namespace {

struct Collector {
    std::mutex mu;
    std::vector<Frame> frames;
    FrameSource::Sink sink() {
        return [this](Frame&& f) {
            std::lock_guard lk(mu);
            frames.push_back(std::move(f));
        };
    }
    std::size_t size() {
        std::lock_guard lk(mu);
        return frames.size();
    }
};

// Waits (bounded) until the source reports `state`.
bool wait_state(const FrameSource& s, SourceState state, std::chrono::milliseconds limit) {
    const auto end = std::chrono::steady_clock::now() + limit;
    while (std::chrono::steady_clock::now() < end) {
        if (s.stats().state == state) return true;
        std::this_thread::sleep_for(5ms);
    }
    return s.stats().state == state;
}

// This file's folders: seamtrack_sources_PID_N.
struct TempDir : seamtrack::test::TempDir {
    TempDir() : seamtrack::test::TempDir("seamtrack_sources") {}
};

cv::Mat pattern(int w, int h, int k) {
    cv::Mat m(h, w, CV_8UC1);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) m.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>((x * 3 + y * 5 + k * 17) % 256);
    return m;
}

}  // namespace

TEST(SourcesFile, DatasetFolderDeliversEveryFrameInOrder) {
    const fs::path dir = fs::path(SEAMTRACK_SOURCE_DIR "/tests/data/datasets") / "d1_straight_rust";
    ASSERT_TRUE(fs::exists(dir / "meta.json")) << "sample dataset missing: " << dir;
    const auto meta = seamtrack::eval::load_meta(dir);
    FileSource src({dir.string(), 0.0, false});  // as fast as possible
    Collector c;
    src.start(c.sink());
    EXPECT_EQ(src.kind(), FileSource::Kind::kDataset);
    ASSERT_TRUE(wait_state(src, SourceState::kFinished, 60s));
    src.stop();
    ASSERT_EQ(c.size(), static_cast<std::size_t>(meta.frames));
    const auto st = src.stats();
    EXPECT_EQ(st.frames_delivered, static_cast<std::uint64_t>(meta.frames));
    EXPECT_EQ(st.rejected_frames, 0u);
    EXPECT_EQ(st.state, SourceState::kFinished);
    for (std::size_t i = 0; i < c.frames.size(); ++i) {
        const Frame& f = c.frames[i];
        EXPECT_EQ(f.sequence, i + 1);
        EXPECT_EQ(f.camera_frame_id, i);
        EXPECT_EQ(f.gray.type(), CV_8UC1);
        EXPECT_EQ(f.gray.cols, meta.width);
        EXPECT_EQ(f.gray.rows, meta.height);
    }
    // Byte-exact against the file for a few frames.
    for (std::size_t n : {std::size_t{0}, c.frames.size() / 2, c.frames.size() - 1}) {
        const cv::Mat ref = cv::imread(seamtrack::eval::frame_path(dir, n).string(), cv::IMREAD_UNCHANGED);
        ASSERT_FALSE(ref.empty());
        EXPECT_EQ(cv::norm(ref, c.frames[n].gray, cv::NORM_INF), 0.0) << "frame " << n;
    }
}

TEST(SourcesFile, ImageFolderSkipsCorruptAndWrongSizeFiles) {
    TempDir tmp;
    const int W = 64, H = 48;
    cv::imwrite((tmp.path / "a_000.png").string(), pattern(W, H, 0));
    {
        std::ofstream bad(tmp.path / "a_001.png", std::ios::binary);
        bad << "this is not a png";
    }
    cv::Mat colour;
    cv::cvtColor(pattern(W, H, 2), colour, cv::COLOR_GRAY2BGR);
    cv::imwrite((tmp.path / "a_002.bmp").string(), colour);  // colour -> grey
    cv::imwrite((tmp.path / "a_003.png").string(), pattern(W + 8, H, 3));  // wrong size
    cv::Mat sixteen;
    pattern(W, H, 4).convertTo(sixteen, CV_16U, 256.0);
    cv::imwrite((tmp.path / "a_004.tiff").string(), sixteen);  // 16-bit -> high byte
    {
        std::ofstream txt(tmp.path / "notes.txt");
        txt << "ignored";
    }

    FileSource src({tmp.path.string(), 0.0, false});
    Collector c;
    src.start(c.sink());
    ASSERT_TRUE(wait_state(src, SourceState::kFinished, 10s));
    src.stop();
    ASSERT_EQ(c.size(), 3u);
    const auto st = src.stats();
    EXPECT_EQ(st.rejected_frames, 2u);
    EXPECT_FALSE(st.last_error.empty());
    EXPECT_EQ(c.frames[0].camera_frame_id, 0u);
    EXPECT_EQ(c.frames[1].camera_frame_id, 2u);
    EXPECT_EQ(c.frames[1].missing_before, 1u);
    EXPECT_EQ(c.frames[2].camera_frame_id, 4u);
    EXPECT_EQ(c.frames[2].missing_before, 1u);
    EXPECT_EQ(cv::norm(c.frames[0].gray, pattern(W, H, 0), cv::NORM_INF), 0.0);
    EXPECT_LE(cv::norm(c.frames[1].gray, pattern(W, H, 2), cv::NORM_INF), 1.0);  // BGR->grey rounding
    EXPECT_EQ(cv::norm(c.frames[2].gray, pattern(W, H, 4), cv::NORM_INF), 0.0);
    for (const auto& f : c.frames) {
        EXPECT_EQ(f.gray.type(), CV_8UC1);
        EXPECT_EQ(f.gray.size(), cv::Size(W, H));
    }
}

TEST(SourcesFile, LoopRestartsAndKeepsNumbering) {
    TempDir tmp;
    for (int k = 0; k < 3; ++k) cv::imwrite((tmp.path / ("f" + std::to_string(k) + ".png")).string(), pattern(16, 16, k));
    FileSource src({tmp.path.string(), 0.0, true});
    Collector c;
    src.start(c.sink());
    const auto end = std::chrono::steady_clock::now() + 10s;
    while (c.size() < 10 && std::chrono::steady_clock::now() < end) std::this_thread::sleep_for(1ms);
    src.stop();
    ASSERT_GE(c.size(), 10u);
    EXPECT_EQ(src.stats().state, SourceState::kStopped);
    for (std::size_t i = 0; i < 10; ++i) {
        EXPECT_EQ(c.frames[i].camera_frame_id, i);
        EXPECT_EQ(cv::norm(c.frames[i].gray, pattern(16, 16, static_cast<int>(i % 3)), cv::NORM_INF), 0.0);
    }
}

TEST(SourcesFile, VideoFileIsReadAsGrey) {
    TempDir tmp;
    const fs::path video = tmp.path / "clip.avi";
    const int W = 160, H = 120, N = 12;
    {
        cv::VideoWriter w(video.string(), cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10.0, cv::Size(W, H), true);
        // OpenCV's own AVI/MJPEG writer is built into every libopencv-videoio: no codec to miss.
        ASSERT_TRUE(w.isOpened()) << "cannot write an MJPG AVI to " << video;
        for (int k = 0; k < N; ++k) {
            cv::Mat g(H, W, CV_8UC1, cv::Scalar(20 * k));
            cv::Mat bgr;
            cv::cvtColor(g, bgr, cv::COLOR_GRAY2BGR);
            w.write(bgr);
        }
    }
    FileSource src({video.string(), 0.0, false});
    Collector c;
    src.start(c.sink());
    EXPECT_EQ(src.kind(), FileSource::Kind::kVideo);
    ASSERT_TRUE(wait_state(src, SourceState::kFinished, 20s));
    src.stop();
    ASSERT_EQ(c.size(), static_cast<std::size_t>(N));
    for (int k = 0; k < N; ++k) {
        const Frame& f = c.frames[static_cast<std::size_t>(k)];
        EXPECT_EQ(f.gray.type(), CV_8UC1);
        EXPECT_EQ(f.gray.size(), cv::Size(W, H));
        EXPECT_NEAR(cv::mean(f.gray)[0], 20.0 * k, 4.0) << "frame " << k;  // lossy codec
    }
}

TEST(SourcesFile, BadPathsThrowNamingThePath) {
    TempDir tmp;
    const std::string missing = (tmp.path / "no_such_dir").string();
    for (const std::string& p : {missing, tmp.path.string() /* empty folder */, (tmp.path / "x.avi").string()}) {
        FileSource src({p, 10.0, false});
        try {
            src.start([](Frame&&) {});
            ADD_FAILURE() << "no exception for " << p;
        } catch (const std::runtime_error& e) {
            EXPECT_NE(std::string(e.what()).find(p), std::string::npos) << e.what();
            EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos);
        }
    }
    {
        std::ofstream junk(tmp.path / "junk.avi");
        junk << "not a video";
    }
    FileSource src({(tmp.path / "junk.avi").string(), 10.0, false});
    EXPECT_THROW(src.start([](Frame&&) {}), std::runtime_error);
    // A dataset folder with a broken meta.json.
    const fs::path ds = tmp.path / "ds";
    fs::create_directories(ds / "frames");
    {
        std::ofstream meta(ds / "meta.json");
        meta << "{ broken";
    }
    FileSource bad_ds({ds.string(), 10.0, false});
    EXPECT_THROW(bad_ds.start([](Frame&&) {}), std::runtime_error);
}

TEST(SourcesFile, PacingFollowsTheFrameRate) {
    TempDir tmp;
    for (int k = 0; k < 6; ++k) cv::imwrite((tmp.path / ("f" + std::to_string(k) + ".png")).string(), pattern(8, 8, k));
    FileSource src({tmp.path.string(), 20.0, false});  // 6 frames at 20 fps: 5 periods = 250 ms
    Collector c;
    const auto t0 = std::chrono::steady_clock::now();
    src.start(c.sink());
    ASSERT_TRUE(wait_state(src, SourceState::kFinished, 10s));
    src.stop();
    ASSERT_EQ(c.size(), 6u);
    const auto span = c.frames.back().capture_time - c.frames.front().capture_time;
    EXPECT_GE(span, 240ms);  // paced, not as fast as possible
    for (std::size_t i = 1; i < c.frames.size(); ++i) {
        EXPECT_GT(c.frames[i].capture_time, c.frames[i - 1].capture_time);
        EXPECT_GE(c.frames[i].capture_time - t0, (i * 50ms) - 5ms) << i;  // never early against the schedule
    }
}

TEST(SourcesFile, StopMidRunIsPromptAndIdempotent) {
    TempDir tmp;
    for (int k = 0; k < 3; ++k) cv::imwrite((tmp.path / ("f" + std::to_string(k) + ".png")).string(), pattern(8, 8, k));
    FileSource src({tmp.path.string(), 0.5, true});  // one frame per 2 s
    std::atomic<int> n{0};
    src.start([&](Frame&&) { ++n; });
    const auto end = std::chrono::steady_clock::now() + 5s;
    while (n.load() < 1 && std::chrono::steady_clock::now() < end) std::this_thread::sleep_for(1ms);
    ASSERT_EQ(n.load(), 1);
    const auto t0 = std::chrono::steady_clock::now();
    src.stop();
    EXPECT_LT(std::chrono::steady_clock::now() - t0, 1s);  // did not wait out the 2 s period
    src.stop();
    EXPECT_EQ(src.stats().state, SourceState::kStopped);
    EXPECT_EQ(n.load(), 1);
}
