// GigE sources over real GVCP/GVSP on 127.0.0.1: the in-process simulated
// camera, and GigECameraSource against the arv-fake-gv-camera-0.8 process
// (kill / restart / reconnect, frame-id wrap), and a missing camera.
// Only one camera can serve on 127.0.0.1:3956: every test here holds an
// exclusive file lock while it uses the port, and waits for the port to be free.
#include <gtest/gtest.h>

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <spawn.h>
#include <sys/file.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/core.hpp>

#include <arv.h>

#include "service/sources/aravis_runtime.hpp"
#include "service/sources/gige_camera_source.hpp"
#include "service/sources/simulated_camera.hpp"
#include "gige_test_support.hpp"
#include "tests/support/gvcp_port.hpp"
#include "tests/support/vision_scenes.hpp"
#include "tests/support/wait_until.hpp"

extern char** environ;

using namespace seamtrack::service;
using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;
using namespace seamtrack::test;  // tests/support, gige_test_support.hpp

namespace {

// arv_shutdown() once, after every test of the binary.
[[maybe_unused]] const auto* const g_env = ::testing::AddGlobalTestEnvironment(new AravisEnv);

std::optional<std::string> find_on_path(const std::string& name) {
    const char* path = std::getenv("PATH");
    std::string p = path != nullptr ? path : "/usr/bin:/bin";
    std::size_t start = 0;
    while (start <= p.size()) {
        const std::size_t end = p.find(':', start);
        const std::string dir = p.substr(start, end == std::string::npos ? std::string::npos : end - start);
        const std::filesystem::path cand = std::filesystem::path(dir.empty() ? "." : dir) / name;
        if (::access(cand.c_str(), X_OK) == 0) return cand.string();
        if (end == std::string::npos) break;
        start = end + 1;
    }
    return std::nullopt;
}

// The fake camera process; killed and reaped in the destructor whatever happens.
class FakeCameraProcess {
public:
    explicit FakeCameraProcess(std::string exe) : exe_(std::move(exe)) {}
    ~FakeCameraProcess() { kill(); }
    FakeCameraProcess(const FakeCameraProcess&) = delete;
    FakeCameraProcess& operator=(const FakeCameraProcess&) = delete;

    bool spawn() {
        if (!wait_gvcp_port_free()) return false;
        std::vector<std::string> args{exe_, "-i", "127.0.0.1"};
        std::vector<char*> argv;
        for (auto& a : args) argv.push_back(a.data());
        argv.push_back(nullptr);
        posix_spawn_file_actions_t fa;
        posix_spawn_file_actions_init(&fa);
        posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
        posix_spawn_file_actions_addopen(&fa, 2, "/dev/null", O_WRONLY, 0);
        const int rc = posix_spawn(&pid_, exe_.c_str(), &fa, nullptr, argv.data(), environ);
        posix_spawn_file_actions_destroy(&fa);
        if (rc != 0) {
            pid_ = -1;
            return false;
        }
        // Serving once the port is taken (bounded).
        const auto end = Clock::now() + 5s;
        while (gvcp_port_free() && Clock::now() < end) std::this_thread::sleep_for(20ms);
        return !gvcp_port_free();
    }
    void kill() {
        if (pid_ <= 0) return;
        ::kill(pid_, SIGKILL);
        int status = 0;
        while (::waitpid(pid_, &status, 0) < 0 && errno == EINTR) {
        }
        pid_ = -1;
    }

private:
    std::string exe_;
    pid_t pid_ = -1;
};

// Aravis' fake GigE camera served inside this process on 127.0.0.1 (an Aravis
// user while it lives), released at the end of the test.
class InProcessFakeCamera {
public:
    explicit InProcessFakeCamera(const char* serial) {
        aravis_runtime_acquire();
        gv_ = arv_gv_fake_camera_new("127.0.0.1", serial);
    }
    ~InProcessFakeCamera() {
        if (gv_ != nullptr) g_object_unref(gv_);
        aravis_runtime_release();
    }
    InProcessFakeCamera(const InProcessFakeCamera&) = delete;
    InProcessFakeCamera& operator=(const InProcessFakeCamera&) = delete;
    ArvGvFakeCamera* get() const { return gv_; }
    bool running() const { return gv_ != nullptr && arv_gv_fake_camera_is_running(gv_); }

private:
    ArvGvFakeCamera* gv_ = nullptr;
};

bool cam_running_hint(const FakeCameraProcess&) { return !gvcp_port_free(); }

struct Record {
    std::uint64_t sequence, id, missing;
    int ring;          // sim: ring frame found by id, -1 unknown
    bool content_ok;   // matches the expected pixels
    int w, h;
    Clock::time_point capture, arrival;
};

}  // namespace

// ------------------------------------------------------------ simulated camera

TEST(SourcesSimCamera, ServesTheRingThroughAravis) {
    GvcpPortLock lock;
    ASSERT_TRUE(wait_gvcp_port_free()) << "GVCP port 3956 busy on 127.0.0.1";
    SimulatedCameraConfig cfg = sim_camera_config(640, 480, 30, 8);
    cfg.wobble_mm = 1.5;
    for (int run = 0; run < 2; ++run) {  // restart in the same process works
        SCOPED_TRACE("run " + std::to_string(run));
        SimulatedCameraSource src(cfg);
        std::mutex mu;
        std::vector<Record> recs;
        src.start([&](Frame&& f) {
            const int ring = src.ring_index(f.camera_frame_id);
            bool ok = false;
            if (ring >= 0 && f.gray.size() == src.ring_image(ring).size())
                ok = cv::norm(f.gray, src.ring_image(ring), cv::NORM_INF) == 0.0;
            std::lock_guard lk(mu);
            recs.push_back({f.sequence, f.camera_frame_id, f.missing_before, ring, ok, f.gray.cols, f.gray.rows,
                            f.capture_time, Clock::now()});
        });
        ASSERT_EQ(src.ring_size(), 8);
        ASSERT_TRUE(wait_until([&] { std::lock_guard lk(mu); return recs.size() >= 20; }, 15s))
            << src.stats().last_error;
        const auto st = src.stats();
        EXPECT_EQ(st.state, SourceState::kStreaming);
        EXPECT_TRUE(st.connected);
        EXPECT_NE(st.description.find("640x480 Mono8"), std::string::npos) << st.description;
        const auto t0 = Clock::now();
        src.stop();
        EXPECT_LT(Clock::now() - t0, 2s);
        EXPECT_EQ(src.stats().state, SourceState::kStopped);
        std::lock_guard lk(mu);
        const std::size_t n = recs.size();
        for (std::size_t i = 0; i < n; ++i) {
            const Record& r = recs[i];
            EXPECT_EQ(r.sequence, i + 1);
            EXPECT_EQ(r.w, 640);
            EXPECT_EQ(r.h, 480);
            EXPECT_GE(r.ring, 0);
            EXPECT_TRUE(r.content_ok) << "frame " << i << " ring " << r.ring;
            EXPECT_LE(r.capture, r.arrival);
            EXPECT_LT(r.arrival - r.capture, 1s);
            if (i > 0) {
                EXPECT_GT(r.id, recs[i - 1].id);
                // Consecutive ids, consecutive ring frames. (missing == 0 is not enough:
                // an incomplete buffer's id is in the gap too, counted as a stream error.)
                if (r.id == recs[i - 1].id + 1) {
                    EXPECT_EQ(r.ring, (recs[i - 1].ring + 1) % 8) << "frame " << i;
                }
            }
        }
        // Different ring frames differ (the lines sway).
        EXPECT_GT(cv::norm(src.ring_image(0), src.ring_image(2), cv::NORM_INF), 0.0);
    }
}

TEST(SourcesSimCamera, TruthIsConstantWithoutWobble) {
    SimulatedCameraConfig cfg;
    cfg.scene = centred_scene(320, 240);
    cfg.ring_frames = 6;
    cfg.wobble_mm = 0;
    for (int i = 0; i < 6; ++i) {
        const auto t = SimulatedCameraSource::truth_lateral_mm(cfg, i);
        EXPECT_DOUBLE_EQ(t[0], cfg.scene.calibration_x_mm);
        EXPECT_DOUBLE_EQ(t[1], cfg.scene.calibration_x_mm + cfg.scene.line_spacing_mm);
        // The rendered frame agrees with the analytic truth.
        const auto f = seamtrack::vision::SceneGenerator(SimulatedCameraSource::ring_spec(cfg, i), cfg.seed).render(0);
        EXPECT_NEAR(f.lateral_mm[0], t[0], 1e-9);
        EXPECT_NEAR(f.lateral_mm[1], t[1], 1e-9);
    }
    cfg.wobble_mm = 1.5;
    EXPECT_NEAR(SimulatedCameraSource::truth_lateral_mm(cfg, 0)[0], cfg.scene.calibration_x_mm, 1e-12);
    EXPECT_NEAR(SimulatedCameraSource::truth_lateral_mm(cfg, 1)[0] - cfg.scene.calibration_x_mm,
                1.5 * std::sin(2 * M_PI / 6), 1e-12);
}

TEST(SourcesSimCamera, BadConfigThrows) {
    SimulatedCameraConfig cfg;
    cfg.scene = centred_scene(0, 480);
    EXPECT_THROW(SimulatedCameraSource(cfg).start([](Frame&&) {}), std::runtime_error);
    cfg.scene = centred_scene(64, 48);
    cfg.frame_rate_hz = 0;
    EXPECT_THROW(SimulatedCameraSource(cfg).start([](Frame&&) {}), std::runtime_error);
}

// 768x576 at 100 fps for 10 s: prints delivered/expected and missing frames.
// Long (about 12 s): runs only with SEAMTRACK_SOURCES_PERF=1. Asserts
// correctness (frames flow, no rejected/failed buffers), not speed.
TEST(SourcesSimCamera, Measure768x576At100Fps) {
    if (std::getenv("SEAMTRACK_SOURCES_PERF") == nullptr)
        GTEST_SKIP() << "opt-in manual measurement (about 12 s): set SEAMTRACK_SOURCES_PERF=1 to run it";
    GvcpPortLock lock;
    ASSERT_TRUE(wait_gvcp_port_free());
    const SimulatedCameraConfig cfg = sim_camera_config(768, 576, 100, 48);
    SimulatedCameraSource src(cfg);
    std::atomic<std::uint64_t> n{0}, missing{0}, bad{0};
    std::atomic<std::uint64_t> first_id{0}, last_id{0};
    src.start([&](Frame&& f) {
        if (n.load() == 0) first_id = f.camera_frame_id;
        last_id = f.camera_frame_id;
        if (n.load() > 0) missing += f.missing_before;
        const int ring = src.ring_index(f.camera_frame_id);
        if (ring < 0 || cv::norm(f.gray, src.ring_image(ring), cv::NORM_INF) != 0.0) ++bad;
        ++n;
    });
    ASSERT_TRUE(wait_until([&] { return n.load() > 0; }, 15s)) << src.stats().last_error;
    const std::uint64_t n0 = n.load();
    const auto t0 = Clock::now();
    std::this_thread::sleep_for(10s);
    const std::uint64_t n1 = n.load();
    const double secs = std::chrono::duration<double>(Clock::now() - t0).count();
    const auto st = src.stats();
    src.stop();
    std::printf("[measure] %.2f s: delivered %llu, expected %.0f, missing (id gaps) %llu, stats.missing %llu, "
                "rejected %llu, stream_errors %llu, underruns %llu, content mismatches %llu, rate %.1f Hz, %s\n",
                secs, static_cast<unsigned long long>(n1 - n0), secs * 100.0,
                static_cast<unsigned long long>(missing.load()), static_cast<unsigned long long>(st.missing_frames),
                static_cast<unsigned long long>(st.rejected_frames), static_cast<unsigned long long>(st.stream_errors),
                static_cast<unsigned long long>(st.underruns), static_cast<unsigned long long>(bad.load()),
                st.frame_rate_hz, st.description.c_str());
    EXPECT_GT(n1, n0);
    EXPECT_EQ(bad.load(), 0u);
    EXPECT_EQ(st.rejected_frames, 0u);
}

// ------------------------------------------------------------ real fake camera process

namespace {

// The frames a source hands over from arv-fake-gv-camera, each checked against
// the fake's pattern, (x + y + frame_id) % 255 with frame_id the raw 16-bit id.
class FakePatternRecorder {
public:
    FrameSource::Sink sink() {
        return [this](Frame&& f) {
            const unsigned raw = static_cast<unsigned>(f.camera_frame_id & 0xFFFF);
            bool ok = f.gray.type() == CV_8UC1;
            for (int y = 0; ok && y < f.gray.rows; y += 37)
                for (int x = 0; ok && x < f.gray.cols; x += 29)
                    ok = f.gray.at<std::uint8_t>(y, x) == static_cast<std::uint8_t>((x + y + raw) % 255);
            std::lock_guard lk(mu_);
            recs_.push_back({f.sequence, f.camera_frame_id, f.missing_before, -1, ok, f.gray.cols, f.gray.rows,
                             f.capture_time, Clock::now()});
        };
    }
    std::size_t count() const {
        std::lock_guard lk(mu_);
        return recs_.size();
    }
    // `f` on the records, under the lock (the source's thread adds to them meanwhile).
    template <class F>
    auto with_records(F&& f) const {
        std::lock_guard lk(mu_);
        return f(recs_);
    }

private:
    mutable std::mutex mu_;
    std::vector<Record> recs_;
};

// Every record in order, 512 x 512 with the fake's pattern; ids increasing and
// consecutive except for gaps the source counted (`st`, read after the records).
void expect_ids_account_for_every_frame(const std::vector<Record>& recs, const SourceStats& st, bool wrapped) {
    const std::uint64_t unusable = st.stream_errors + st.rejected_frames;
    std::uint64_t unusable_in_gaps = 0;
    if (wrapped) {
        EXPECT_LT(recs.front().id, 65536u);
    }
    for (std::size_t i = 0; i < recs.size(); ++i) {
        EXPECT_EQ(recs[i].sequence, i + 1);
        EXPECT_TRUE(recs[i].content_ok) << "frame " << i << " id " << recs[i].id;
        EXPECT_EQ(recs[i].w, 512);
        EXPECT_EQ(recs[i].h, 512);
        EXPECT_LE(recs[i].capture, recs[i].arrival);
        if (i > 0) {
            EXPECT_GT(recs[i].id, recs[i - 1].id);
            // Ids are consecutive except for counted gaps; 0 is skipped at the wrap.
            // A gap holds ids never seen (missing_before) and ids that arrived
            // unusable (an incomplete buffer: counted in stream_errors, not as
            // missing; seen under TSan, where the slowed receiver loses packets).
            const std::uint64_t step = recs[i].id - recs[i - 1].id;
            const bool across_wrap = (recs[i - 1].id >> 16) != (recs[i].id >> 16);
            const std::uint64_t accounted = 1 + recs[i].missing + (across_wrap ? 1 : 0);
            EXPECT_GE(step, accounted) << "frame " << i;
            if (step > accounted) unusable_in_gaps += step - accounted;
        }
    }
    EXPECT_LE(unusable_in_gaps, unusable)
        << "id gaps not explained by missing_before, stream_errors or rejected_frames";
}

}  // namespace

TEST(SourcesGigE, StreamsDetectsLossAndReconnects) {
    const auto exe = find_on_path("arv-fake-gv-camera-0.8");
    ASSERT_TRUE(exe) << "arv-fake-gv-camera-0.8 not on PATH (Debian aravis-tools, installed by scripts/setup.sh)";
    GvcpPortLock lock;
    FakeCameraProcess cam(*exe);
    ASSERT_TRUE(cam.spawn()) << "cannot start the fake camera (port busy?)";

    GigECameraConfig cfg = loopback_camera_config();
    cfg.roi_width = 512;  // the fake's default 512x512 (0 would mean its full 2048x2048 sensor)
    cfg.roi_height = 512;
    cfg.frame_timeout = 500ms;
    cfg.reconnect_initial = 250ms;
    cfg.reconnect_max = 1000ms;
    GigECameraSource src(cfg);
    FakePatternRecorder frames;
    src.start(frames.sink());
    ASSERT_TRUE(wait_until([&] { return frames.count() >= 10; }, 15s)) << src.stats().last_error;
    EXPECT_EQ(src.stats().state, SourceState::kStreaming);
    EXPECT_NE(src.stats().description.find("512x512 Mono8"), std::string::npos) << src.stats().description;

    // Frame ids unwrap across 65535 (the fake starts near 65400, 25 fps).
    const bool wrapped = wait_until(
        [&] {
            return frames.with_records([](const auto& recs) { return !recs.empty() && recs.back().id > 65536 + 5; });
        },
        12s, 50ms);
    frames.with_records([&](const std::vector<Record>& recs) {
        // Stats read after the records: every unusable buffer whose id lies in a
        // recorded gap is counted in them already (more may follow the last record).
        expect_ids_account_for_every_frame(recs, src.stats(), wrapped);
        return 0;
    });
    if (!wrapped) ADD_FAILURE() << "no frame id wrap seen within 12 s";

    // Kill the camera: the source notices within 1 s.
    const std::uint64_t before_kill = src.stats().frames_delivered;
    cam.kill();
    const auto t_kill = Clock::now();
    ASSERT_TRUE(wait_until([&] { return src.stats().state != SourceState::kStreaming; }, 3s, 5ms));
    const auto detect_ms = std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - t_kill).count();
    std::printf("[measure] kill -> not streaming: %lld ms (state %s)\n", static_cast<long long>(detect_ms),
                to_string(src.stats().state));
    EXPECT_LE(detect_ms, 1000);
    const auto s1 = src.stats();
    EXPECT_TRUE(s1.state == SourceState::kDisconnected || s1.state == SourceState::kConnecting) << to_string(s1.state);
    EXPECT_FALSE(s1.connected);

    // Restart it: the source reconnects by itself and frames flow again.
    ASSERT_TRUE(cam.spawn());
    const auto t_restart = Clock::now();
    ASSERT_TRUE(wait_until([&] {
        const auto s = src.stats();
        return s.reconnects >= 1 && s.state == SourceState::kStreaming && s.frames_delivered >= before_kill + 5;
    }, 20s, 20ms)) << src.stats().last_error;
    std::printf("[measure] restart -> streaming again: %.2f s, connect failures %llu\n",
                std::chrono::duration<double>(Clock::now() - t_restart).count(),
                static_cast<unsigned long long>(src.stats().connect_failures));
    frames.with_records([](const std::vector<Record>& recs) {
        for (std::size_t i = 1; i < recs.size(); ++i) EXPECT_GT(recs[i].id, recs[i - 1].id);
        EXPECT_TRUE(recs.back().content_ok);
        return 0;
    });
    const auto t_stop = Clock::now();
    src.stop();
    EXPECT_LT(Clock::now() - t_stop, 2s);
    const std::size_t after_stop = frames.count();
    std::this_thread::sleep_for(100ms);
    EXPECT_EQ(frames.count(), after_stop);  // no sink calls after stop()
    EXPECT_EQ(src.stats().state, SourceState::kStopped);
}

TEST(SourcesGigE, MissingCameraKeepsConnecting) {
    GvcpPortLock lock;
    // Like the other camera tests: a port still taken after the lock and 20 s is a stray
    // camera process (not one of ours, they take the lock), which fails, not skips.
    ASSERT_TRUE(wait_gvcp_port_free()) << "GVCP port 3956 busy on 127.0.0.1: a camera is serving there, cannot test a missing one";
    GigECameraConfig cfg = loopback_camera_config();
    cfg.reconnect_initial = 50ms;
    cfg.reconnect_max = 200ms;
    GigECameraSource src(cfg);
    std::atomic<int> frames{0};
    src.start([&](Frame&&) { ++frames; });
    ASSERT_TRUE(wait_until([&] { return src.stats().connect_failures >= 2; }, 20s)) << src.stats().last_error;
    const auto st = src.stats();
    EXPECT_EQ(st.state, SourceState::kConnecting);
    EXPECT_FALSE(st.connected);
    EXPECT_FALSE(st.last_error.empty());
    const auto t0 = Clock::now();
    src.stop();
    const auto stop_ms = std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - t0).count();
    std::printf("[measure] stop while connecting: %lld ms\n", static_cast<long long>(stop_ms));
    EXPECT_LT(stop_ms, 3000);
    EXPECT_EQ(frames.load(), 0);
    EXPECT_EQ(src.stats().state, SourceState::kStopped);
    src.stop();  // idempotent
}

TEST(SourcesGigE, StopIsQuickWhileTheCameraIsGone) {
    const auto exe = find_on_path("arv-fake-gv-camera-0.8");
    ASSERT_TRUE(exe) << "arv-fake-gv-camera-0.8 not on PATH (Debian aravis-tools, installed by scripts/setup.sh)";
    GvcpPortLock lock;
    FakeCameraProcess cam(*exe);
    ASSERT_TRUE(cam.spawn());
    GigECameraConfig cfg = loopback_camera_config();
    cfg.roi_width = 256;
    cfg.roi_height = 256;
    for (const auto pause : {0ms, 450ms, 700ms, 1500ms}) {  // streaming-but-dead, detecting, tearing down, reconnecting
        if (!cam_running_hint(cam)) {
            ASSERT_TRUE(cam.spawn());
        }
        GigECameraSource src(cfg);
        std::atomic<int> frames{0};
        src.start([&](Frame&&) { ++frames; });
        ASSERT_TRUE(wait_until([&] { return frames.load() >= 3; }, 15s)) << src.stats().last_error;
        cam.kill();
        std::this_thread::sleep_for(pause);
        const auto state = src.stats().state;
        const auto t0 = Clock::now();
        src.stop();
        const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - t0).count();
        std::printf("[measure] stop %lld ms after kill (state %s): %lld ms\n", static_cast<long long>(pause.count()),
                    to_string(state), static_cast<long long>(ms));
        EXPECT_LT(ms, 3000);
        EXPECT_EQ(src.stats().state, SourceState::kStopped);
        // The camera forgets its dead controller only after its heartbeat
        // timeout; a fresh process has no such state.
        ASSERT_TRUE(cam.spawn());
    }
}

// The camera revokes our control (as after a heartbeat timeout): Aravis'
// heartbeat thread emits control-lost, the source tears down and reconnects.
// frame_timeout is long here, so only control-lost can end the session quickly.
TEST(SourcesGigE, ControlLostIsNoticedAndRecovered) {
    GvcpPortLock lock;
    ASSERT_TRUE(wait_gvcp_port_free());
    const InProcessFakeCamera fake("CTRL-LOST");
    ASSERT_TRUE(fake.running());
    ArvGvFakeCamera* gv = fake.get();
    GigECameraConfig cfg = loopback_camera_config();
    cfg.roi_width = 128;
    cfg.roi_height = 128;
    cfg.frame_timeout = 20000ms;
    cfg.reconnect_initial = 100ms;
    GigECameraSource src(cfg);
    std::atomic<int> frames{0};
    src.start([&](Frame&&) { ++frames; });
    ASSERT_TRUE(wait_until([&] { return frames.load() >= 3; }, 15s)) << src.stats().last_error;
    arv_fake_camera_set_control_channel_privilege(arv_gv_fake_camera_get_fake_camera(gv), 0);
    const auto t0 = Clock::now();
    ASSERT_TRUE(wait_until([&] { return src.stats().reconnects >= 1; }, 15s)) << src.stats().last_error;
    std::printf("[measure] control revoked -> reconnected: %.2f s\n",
                std::chrono::duration<double>(Clock::now() - t0).count());
    EXPECT_NE(src.stats().last_error.find("control lost"), std::string::npos) << src.stats().last_error;
    EXPECT_EQ(src.stats().timeouts, 0u);
    const int f1 = frames.load();
    EXPECT_TRUE(wait_until([&] { return frames.load() >= f1 + 3; }, 15s)) << src.stats().last_error;
    src.stop();
}

// Mono16 from the in-process fake camera (its default ramp) arrives shifted to 8 bit.
TEST(SourcesGigE, Mono16IsShiftedTo8Bit) {
    GvcpPortLock lock;
    ASSERT_TRUE(wait_gvcp_port_free());
    const InProcessFakeCamera fake("MONO16");
    ASSERT_TRUE(fake.running());
    GigECameraConfig cfg = loopback_camera_config();
    cfg.pixel_format = "Mono16";
    cfg.roi_width = 200;
    cfg.roi_height = 100;
    GigECameraSource src(cfg);
    std::atomic<int> frames{0}, good{0};
    src.start([&](Frame&& f) {
        const unsigned raw = static_cast<unsigned>(f.camera_frame_id & 0xFFFF);
        bool ok = f.gray.type() == CV_8UC1 && f.gray.cols == 200 && f.gray.rows == 100;
        for (int y = 0; ok && y < f.gray.rows; y += 7)
            for (int x = 0; ok && x < f.gray.cols; x += 11)
                ok = f.gray.at<std::uint8_t>(y, x) == static_cast<std::uint8_t>(((256u * (x + y + raw)) % 65535u) >> 8);
        ++frames;
        if (ok) ++good;
    });
    ASSERT_TRUE(wait_until([&] { return frames.load() >= 5; }, 15s)) << src.stats().last_error;
    src.stop();
    EXPECT_EQ(good.load(), frames.load());
    EXPECT_NE(src.stats().description.find("Mono16"), std::string::npos);
}

TEST(SourcesGigE, BadConfigThrows) {
    GigECameraConfig cfg;
    EXPECT_THROW(GigECameraSource(cfg).start([](Frame&&) {}), std::runtime_error);  // no address
    cfg.address = "127.0.0.1";
    cfg.pixel_format = "BayerRG8";
    EXPECT_THROW(GigECameraSource(cfg).start([](Frame&&) {}), std::runtime_error);
}
