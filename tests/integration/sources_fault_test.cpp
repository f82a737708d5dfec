// Fault injection on the simulated GigE camera, received through the normal
// GigECameraSource path (real GVCP/GVSP on 127.0.0.1): frames of the wrong
// size or pixel format are rejected and counted, never delivered; incomplete
// buffers (packets the camera did not send) are counted, never delivered;
// corrupt pixels are delivered (they are a frame of the right size) and the
// engine must not turn them into a confident wrong offset; after each fault
// window frames flow again. Every wait is bounded.
//
// These tests serve a camera on GVCP port 3956: they take the same exclusive
// file lock as tests/integration/sources_camera_test.cpp and wait (bounded)
// for the port to be free.
#include <gtest/gtest.h>

#include <fcntl.h>
#include <netinet/in.h>
#include <sys/file.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/core.hpp>

#include "service/config/service_config.hpp"
#include "service/daemon/daemon.hpp"
#include "service/sources/aravis_runtime.hpp"
#include "service/sources/gige_camera_source.hpp"
#include "service/sources/simulated_camera.hpp"
#include "vision/tracking_engine.hpp"
#include "../sanitizer_build.hpp"
#include "gige_test_support.hpp"
#include "tests/support/gvcp_port.hpp"
#include "tests/support/vision_scenes.hpp"
#include "tests/support/wait_until.hpp"

using namespace seamtrack::service;
using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;
using namespace seamtrack::test;  // tests/support, gige_test_support.hpp

using seamtrack::test::kTimingMeaningful;  // tests/sanitizer_build.hpp

namespace {

[[maybe_unused]] const auto* const g_fault_env = ::testing::AddGlobalTestEnvironment(new AravisEnv);

struct Delivered {
    Clock::time_point at;
    std::uint64_t id = 0;
    int w = 0, h = 0;
    bool content_ok = false;  // pixel-exact the ring frame the camera sent with this id
    CameraFault fault = CameraFault::kNone;
};

// A simulated camera with one kind of register/transport fault, streamed
// through GigECameraSource; records every delivered frame.
struct FaultRun {
    std::mutex mu;
    std::vector<Delivered> frames;
    Clock::time_point last_window_end{};
    SimulatedCameraSource src;  // last: destroyed (stopped) first, before what its sink uses

    explicit FaultRun(SimulatedCameraConfig cfg) : src(std::move(cfg)) {}
    void start() {
        src.start([this](Frame&& f) {
            Delivered d;
            d.at = Clock::now();
            d.id = f.camera_frame_id;
            d.w = f.gray.cols;
            d.h = f.gray.rows;
            d.fault = src.fault_of(f.camera_frame_id);
            const int ring = src.ring_index(f.camera_frame_id);
            d.content_ok = ring >= 0 && f.gray.size() == src.ring_image(ring).size() &&
                           cv::norm(f.gray, src.ring_image(ring), cv::NORM_INF) == 0.0;
            std::lock_guard lk(mu);
            frames.push_back(d);
        });
    }
    std::size_t count() {
        std::lock_guard lk(mu);
        return frames.size();
    }
    std::vector<Delivered> snapshot() {
        std::lock_guard lk(mu);
        return frames;
    }
    // Waits (bounded) until `windows` fault windows have ended, notes when.
    bool wait_windows_ended(std::uint64_t windows, std::chrono::milliseconds limit) {
        const bool ok = wait_until([&] { return src.fault_stats().windows_ended >= windows; }, limit, 5ms);
        last_window_end = Clock::now();
        return ok;
    }
    std::size_t delivered_after(Clock::time_point t) {
        std::lock_guard lk(mu);
        return static_cast<std::size_t>(
            std::count_if(frames.begin(), frames.end(), [&](const Delivered& d) { return d.at > t; }));
    }
    // Milliseconds from `t` to the first frame delivered after it, -1 if none.
    double first_after_ms(Clock::time_point t) {
        std::lock_guard lk(mu);
        for (const Delivered& d : frames)
            if (d.at > t) return std::chrono::duration<double, std::milli>(d.at - t).count();
        return -1;
    }
};

SimulatedCameraConfig fault_config(std::vector<CameraFault> kinds, int windows) {
    SimulatedCameraConfig cfg = sim_camera_config(320, 240, 50, 8);
    cfg.wobble_mm = 1.0;
    cfg.faults.kinds = std::move(kinds);
    cfg.faults.start = 1500ms;  // the client streams well before
    cfg.faults.duration = 1000ms;
    cfg.faults.period = 2000ms;
    cfg.faults.windows = windows;
    cfg.faults.wrong_width = 160;
    cfg.faults.wrong_height = 120;
    return cfg;
}

void print_stats(const char* what, const SourceStats& st, const FaultStats& fs, std::size_t delivered,
                 double recovery_ms) {
    std::printf("[ measured ] %s: windows %llu, frames emitted in windows %llu, delivered %zu, rejected %llu, "
                "stream_errors %llu, missing %llu, timeouts %llu, reconnects %llu, first frame %.0f ms after the "
                "last window; last_error \"%s\"\n",
                what, static_cast<unsigned long long>(fs.windows_ended),
                static_cast<unsigned long long>(fs.faulted_frames), delivered,
                static_cast<unsigned long long>(st.rejected_frames), static_cast<unsigned long long>(st.stream_errors),
                static_cast<unsigned long long>(st.missing_frames), static_cast<unsigned long long>(st.timeouts),
                static_cast<unsigned long long>(st.reconnects), recovery_ms, st.last_error.c_str());
}

struct FaultOutcome {
    SourceStats st;
    FaultStats fs;
    std::vector<Delivered> frames;
};

// Serves `cfg` on the GVCP port (taken for the run) and streams it through its 2 fault
// windows until 10 frames came after the last one (within `resume_limit`); then stops
// and prints what was counted as `what`.
void run_through_windows(SimulatedCameraConfig cfg, std::chrono::milliseconds resume_limit, const char* what,
                         FaultOutcome& out) {
    GvcpPortLock lock;
    ASSERT_TRUE(wait_gvcp_port_free()) << "GVCP port 3956 busy on 127.0.0.1";
    FaultRun run(std::move(cfg));
    run.start();
    ASSERT_TRUE(wait_until([&] { return run.count() > 10; }, 15s)) << run.src.stats().last_error;
    ASSERT_TRUE(run.wait_windows_ended(2, 20s));
    ASSERT_TRUE(wait_until([&] { return run.delivered_after(run.last_window_end) >= 10; }, resume_limit))
        << "no frames after the fault windows: " << run.src.stats().last_error;
    out.st = run.src.stats();
    out.fs = run.src.fault_stats();
    out.frames = run.snapshot();
    run.src.stop();
    print_stats(what, out.st, out.fs, out.frames.size(), run.first_after_ms(run.last_window_end));
}

// The camera kept answering and sending: no timeout, no reconnect.
// Frame ids never seen at all: a few on a machine that keeps up; under a sanitizer the
// slowed receiver really loses frames (TSan: 10), a speed matter, not a counting one.
void expect_streaming_kept_up(const SourceStats& st) {
    EXPECT_EQ(st.timeouts, 0u);
    EXPECT_EQ(st.reconnects, 0u);
    if (kTimingMeaningful) {
        EXPECT_LE(st.missing_frames, 3u);
    }
}

}  // namespace

TEST(SourcesFault, ParsesFaultKindsAndRefusesBadSchedules) {
    using F = CameraFault;
    EXPECT_EQ(parse_camera_faults("wrong-size"), std::vector<F>{F::kWrongSize});
    EXPECT_EQ(parse_camera_faults("corrupt"), (std::vector<F>{F::kNoise, F::kBlack, F::kSaturated, F::kTruncated}));
    EXPECT_EQ(parse_camera_faults("mixed")->size(), 7u);
    EXPECT_EQ(parse_camera_faults("incomplete,black"), (std::vector<F>{F::kIncomplete, F::kBlack}));
    EXPECT_FALSE(parse_camera_faults(""));
    EXPECT_FALSE(parse_camera_faults("wrong-size,"));
    EXPECT_FALSE(parse_camera_faults("sideways"));
    for (F f : {F::kWrongSize, F::kWrongFormat, F::kIncomplete, F::kNoise, F::kBlack, F::kSaturated, F::kTruncated})
        EXPECT_EQ(parse_camera_faults(to_string(f)), std::vector<F>{f}) << to_string(f);

    FaultInjection fi;
    EXPECT_EQ(fi.invalid_reason(768, 576), "");  // no faults: nothing to check
    fi.kinds = {F::kWrongSize};
    EXPECT_EQ(fi.invalid_reason(768, 576), "");
    fi.wrong_width = 768;
    fi.wrong_height = 576;
    EXPECT_NE(fi.invalid_reason(768, 576), "") << "the same size is no fault";
    fi.wrong_width = 1024;
    EXPECT_NE(fi.invalid_reason(768, 576), "") << "larger than the payload: the fake camera cannot send it";
    fi = FaultInjection{};
    fi.kinds = {F::kWrongFormat};
    fi.wrong_pixel_format = 0x01100007;  // Mono16: another payload
    EXPECT_NE(fi.invalid_reason(768, 576), "");
    fi = FaultInjection{};
    fi.kinds = {F::kIncomplete};
    fi.loss_ratio = 0;
    EXPECT_NE(fi.invalid_reason(768, 576), "");
    fi = FaultInjection{};
    fi.kinds = {F::kBlack};
    fi.duration = 2000ms;
    fi.period = 1000ms;
    EXPECT_NE(fi.invalid_reason(768, 576), "");
    SimulatedCameraConfig cfg;
    cfg.scene = centred_scene(64, 48);
    cfg.faults = fi;
    EXPECT_THROW(SimulatedCameraSource(cfg).serve(), std::runtime_error) << "a bad schedule is refused at start";
}

TEST(SourcesFault, WrongSizeFramesAreRejectedCountedNeverDeliveredAndStreamingResumes) {
    FaultOutcome o;
    ASSERT_NO_FATAL_FAILURE(
        run_through_windows(fault_config({CameraFault::kWrongSize}, 2), 5s, "wrong-size 160x120 (2 x 1 s, 50 fps)", o));
    const auto& [st, fs, frames] = o;

    for (const Delivered& d : frames) {
        ASSERT_EQ(d.w, 320) << "frame " << d.id << " of the wrong size was delivered";
        ASSERT_EQ(d.h, 240);
        EXPECT_TRUE(d.content_ok) << "frame " << d.id;
    }
    // About 50 frames per window are emitted at 160x120; all of them are refused.
    EXPECT_GE(st.rejected_frames, 60u);
    EXPECT_LE(st.rejected_frames, fs.faulted_frames);
    EXPECT_NE(st.last_error.find("160x120"), std::string::npos) << st.last_error;
    // Refused frames are counted as refused, not once more as lost frames.
    expect_streaming_kept_up(st);
}

TEST(SourcesFault, WrongFormatFramesAreRejectedCountedNeverDeliveredAndStreamingResumes) {
    FaultOutcome o;
    ASSERT_NO_FATAL_FAILURE(run_through_windows(fault_config({CameraFault::kWrongFormat}, 2), 5s,
                                                "wrong-format BayerRG8 (2 x 1 s, 50 fps)", o));
    const auto& [st, fs, frames] = o;

    // The pixels of a BayerRG8 frame are the scene itself: only the format tells them apart.
    std::size_t delivered_in_window = 0;
    for (const Delivered& d : frames) {
        EXPECT_EQ(d.w, 320);
        EXPECT_TRUE(d.content_ok) << "frame " << d.id;
        if (d.fault == CameraFault::kWrongFormat) ++delivered_in_window;
    }
    EXPECT_GE(st.rejected_frames, 60u);
    EXPECT_LE(st.rejected_frames, fs.faulted_frames);
    // A frame emitted while the window opened (fault flag set, register not yet written) may pass: at most one per window.
    EXPECT_LE(delivered_in_window, 2u) << "BayerRG8 frames were delivered as Mono8";
    EXPECT_NE(st.last_error.find("format"), std::string::npos) << st.last_error;
    expect_streaming_kept_up(st);
}

TEST(SourcesFault, IncompleteBuffersAreCountedNeverDeliveredAndStreamingResumes) {
    SimulatedCameraConfig cfg = fault_config({CameraFault::kIncomplete}, 2);
    cfg.faults.loss_ratio = 0.2;  // 320x240 at packet 8192: 12 packets a frame, ~7 % arrive complete
    // Mostly failed buffers for a second can exceed the frame timeout: the
    // source may reconnect (back-off 250 ms) before frames flow again.
    FaultOutcome o;
    ASSERT_NO_FATAL_FAILURE(
        run_through_windows(cfg, 8s, "incomplete, 20 % of packets not sent (2 x 1 s, 50 fps)", o));
    const auto& [st, fs, frames] = o;

    std::size_t complete_in_window = 0;
    for (const Delivered& d : frames) {
        EXPECT_EQ(d.w, 320);
        // Never half a frame: every delivered frame is pixel-exact what the camera sent.
        EXPECT_TRUE(d.content_ok) << "frame " << d.id << " delivered with other pixels than sent";
        if (d.fault == CameraFault::kIncomplete) ++complete_in_window;
    }
    std::printf("[ measured ] incomplete: %zu frames of the windows arrived complete and were delivered\n",
                complete_in_window);
    EXPECT_GE(st.stream_errors, 40u) << "incomplete buffers not counted";
    EXPECT_EQ(st.rejected_frames, 0u);
    EXPECT_NE(st.last_error, "");
}

namespace {

// The service's defaults (768x576, pitch 0, spacing 35 mm) at 30 fps, wobble 1.5 mm,
// with four 700 ms windows of noise, black, saturated and truncated frames.
ServiceConfig corrupt_content_service_config() {
    ServiceConfig scfg;
    scfg.simulation.frame_rate_hz = 30;
    scfg.simulation.ring_frames = 48;
    scfg.simulation.wobble_mm = 1.5;
    return scfg;
}
SimulatedCameraConfig corrupt_content_camera_config(const ServiceConfig& scfg) {
    SimulatedCameraConfig cfg = make_simulated_camera_config(scfg);
    cfg.camera.packet_socket = use_packet_socket();
    cfg.faults.kinds = {CameraFault::kNoise, CameraFault::kBlack, CameraFault::kSaturated, CameraFault::kTruncated};
    cfg.faults.start = 3000ms;
    cfg.faults.duration = 700ms;
    cfg.faults.period = 1400ms;
    cfg.faults.windows = 4;
    return cfg;
}

// The engine's verdict on one delivered frame.
struct Judged {
    CameraFault fault;
    bool valid;
    double err_um;  // worse of the two lines, valid frames only
    Clock::time_point at;
};

// Per fault kind: frames, valid frames, max error of the valid (um). Every valid
// frame must be within 100 um of the truth.
std::map<CameraFault, std::array<double, 3>> tally(const std::vector<Judged>& all) {
    std::map<CameraFault, std::array<double, 3>> per;
    for (const Judged& r : all) {
        auto& p = per[r.fault];
        p[0] += 1;
        if (r.valid) {
            p[1] += 1;
            p[2] = std::max(p[2], r.err_um);
            EXPECT_LE(r.err_um, 100.0) << to_string(r.fault) << ": valid with an error of " << r.err_um << " um";
        }
    }
    return per;
}

}  // namespace

// Corrupt pixels are a frame of the right size and format: the source delivers
// them, the engine sees them. Acceptable per frame: not valid, or valid within
// 100 um of the truth. Truth: the ring frame's lateral positions (wobble 1.5 mm,
// so a held old result would show as an error).
TEST(SourcesFault, CorruptContentNeverGivesAConfidentWrongOffset) {
    GvcpPortLock lock;
    ASSERT_TRUE(wait_gvcp_port_free()) << "GVCP port 3956 busy on 127.0.0.1";
    const ServiceConfig scfg = corrupt_content_service_config();
    const SimulatedCameraConfig cfg = corrupt_content_camera_config(scfg);
    const PipelineConfig pcfg = make_pipeline_config(scfg);
    seamtrack::vision::TrackingEngine engine(pcfg.detector, pcfg.tracking);

    std::mutex mu;
    std::vector<Judged> results;
    SimulatedCameraSource src(cfg);
    src.start([&](Frame&& f) {
        const int ring = src.ring_index(f.camera_frame_id);
        if (ring < 0) return;
        const auto m = engine.process(f.gray, f.sequence);
        Judged r{src.fault_of(f.camera_frame_id), false, 0, Clock::now()};
        r.valid = m.found && std::min(m.confidence[0], m.confidence[1]) >= pcfg.min_confidence &&
                  std::isfinite(m.offset_mm[0]) && std::isfinite(m.offset_mm[1]);
        if (r.valid) {
            const auto truth = SimulatedCameraSource::truth_lateral_mm(cfg, ring);
            r.err_um = 1000 * std::max(std::abs(m.offset_mm[seamtrack::vision::kCalibration] - truth[0]),
                                       std::abs(m.offset_mm[seamtrack::vision::kGroove] - truth[1]));
        }
        std::lock_guard lk(mu);
        results.push_back(r);
    });
    ASSERT_TRUE(wait_until([&] { return src.fault_stats().windows_ended >= 4; }, 30s)) << src.stats().last_error;
    const auto end = Clock::now();
    auto valid_after_end = [&] {
        std::lock_guard lk(mu);
        return std::count_if(results.begin(), results.end(), [&](const Judged& r) { return r.at > end && r.valid; });
    };
    const bool recovered = wait_until([&] { return valid_after_end() >= 5; }, 10s);
    const SourceStats st = src.stats();
    src.stop();

    std::vector<Judged> all;
    {
        std::lock_guard lk(mu);
        all = results;
    }
    auto per = tally(all);
    double first_valid_ms = -1;
    for (const Judged& r : all)
        if (first_valid_ms < 0 && r.at > end && r.valid)
            first_valid_ms = std::chrono::duration<double, std::milli>(r.at - end).count();
    for (const auto& [f, p] : per)
        std::printf("[ measured ] corrupt content %-10s: %4.0f frames, %4.0f valid, max error of the valid %.1f um\n",
                    to_string(f), p[0], p[1], p[2]);
    std::printf("[ measured ] corrupt content: first valid frame %.0f ms after the last window; source delivered %llu, "
                "rejected %llu\n",
                first_valid_ms, static_cast<unsigned long long>(st.frames_delivered),
                static_cast<unsigned long long>(st.rejected_frames));
    for (CameraFault f : cfg.faults.kinds) EXPECT_GE(per[f][0], 5) << to_string(f) << ": too few frames seen";
    EXPECT_GE(per[CameraFault::kNone][1], 20) << "the clean frames must be valid";
    EXPECT_EQ(per[CameraFault::kNoise][1], 0) << "uniform noise must never be valid";
    EXPECT_EQ(per[CameraFault::kBlack][1], 0);
    EXPECT_EQ(per[CameraFault::kSaturated][1], 0);
    EXPECT_TRUE(recovered) << "not valid again within 10 s after the faults";
}
