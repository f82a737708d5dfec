// seamtrackd on the GigE path to a camera process that misbehaves on schedule
// (`seamtrack simcam --fault ...`): frames of the wrong size, of the wrong
// pixel format, incomplete frames (GVSP packets not sent), and frames whose
// pixels are not a plate (noise, black, saturated, bottom half missing).
// A mock PLC polls registers 0..70 (the whole map) every ~10 ms throughout:
//  - a read with valid = 1 always has age <= stale limit and offsets within
//    100 um of the truth (straight still lines: calibration -17 mm, groove +18 mm);
//  - the daemon stays alive: process running, /healthz answers, heartbeat advancing;
//  - the camera error counters in /metrics rise; valid comes back after the faults;
//  - SIGTERM ends it with exit 0.
// Loopback only, every wait bounded, children killed by their destructors.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <string>

#include <nlohmann/json.hpp>

#include "daemon_test_support.hpp"

using namespace seamtrack::test;
namespace reg = protocol::reg;
namespace sb = protocol::status_bit;
using Clock = std::chrono::steady_clock;

namespace {

const char* kConfig = R"(
camera: { source: 127.0.0.1 }
simulation: { frame_rate_hz: 30, ring_frames: 16, wobble_mm: 0, seed: 5, line_spacing_mm: 35, calibration_x_mm: -17 }
geometry: { focal_px: 1700, cx: 383.5, cy: 287.5, height_mm: 260, pitch_deg: 0, width: 768, height: 576 }
engine: { expected_spacing_mm: 35 }
)";
constexpr double kGrooveTruthUm = 18000, kCalibrationTruthUm = -17000, kToleranceUm = 100;

struct Window {
    std::string kind;
    Clock::time_point begin, end;
};

// What the PLC saw, per fault kind ("" = outside the windows).
struct Seen {
    int reads = 0, valid = 0;
    int fault = 0, stale = 0, connected = 0;  // reads with these status bits
    double max_err_um = 0;
};

struct FaultScenario {
    std::vector<std::string> kinds;  // one per window, as the camera cycles them
    int start_ms, period_ms, duration_ms;
    std::vector<std::string> extra;  // more simcam flags
};

// What a scenario saw: per fault kind ("" = none), the metrics and /status after the
// last window, and how long after it a valid result came (-1: none).
struct ScenarioResult {
    std::map<std::string, Seen> seen;
    std::string metrics;
    nlohmann::json status;
    double recovery_ms = -1;
};

// `seamtrack simcam` on `config`, running the fault schedule of `sc`.
std::vector<std::string> simcam_argv(const std::string& config, const FaultScenario& sc) {
    std::string kinds;
    for (const auto& k : sc.kinds) kinds += (kinds.empty() ? "" : ",") + k;
    std::vector<std::string> argv{bin_dir() + "/seamtrack",
                                  "simcam",
                                  "--config",
                                  config,
                                  "--fault",
                                  kinds,
                                  "--fault-start-ms",
                                  std::to_string(sc.start_ms),
                                  "--fault-period-ms",
                                  std::to_string(sc.period_ms),
                                  "--fault-duration-ms",
                                  std::to_string(sc.duration_ms),
                                  "--fault-windows",
                                  std::to_string(sc.kinds.size())};
    argv.insert(argv.end(), sc.extra.begin(), sc.extra.end());
    return argv;
}

// The fault windows on our clock, the camera having started serving at `served`.
std::vector<Window> fault_windows(Clock::time_point served, const FaultScenario& sc) {
    std::vector<Window> windows;
    for (std::size_t i = 0; i < sc.kinds.size(); ++i) {
        const auto b = served + std::chrono::milliseconds(sc.start_ms + static_cast<int>(i) * sc.period_ms);
        windows.push_back({sc.kinds[i], b, b + std::chrono::milliseconds(sc.duration_ms)});
    }
    return windows;
}

std::string kind_at(const std::vector<Window>& windows, Clock::time_point t) {
    for (const Window& w : windows)
        if (t >= w.begin && t < w.end) return w.kind;
    return "";
}

// One read `v` during fault `kind` ("": none) counted in `s`. Never a stale result
// as valid (fatal), never a wrong offset as valid.
void note_read(const std::vector<std::uint16_t>& v, const std::string& kind, Seen& s) {
    ++s.reads;
    s.fault += bit(v, sb::fault);
    s.stale += bit(v, sb::stale);
    s.connected += bit(v, sb::camera_connected);
    if (!bit(v, sb::valid)) return;
    ++s.valid;
    ASSERT_LE(v[reg::age_ms], v[reg::stale_limit_ms])
        << "valid with age " << v[reg::age_ms] << " ms (" << (kind.empty() ? "no fault" : kind) << ")";
    const double eg = std::abs(i32(v, reg::groove_offset_um) - kGrooveTruthUm);
    const double ec = std::abs(i32(v, reg::calibration_offset_um) - kCalibrationTruthUm);
    s.max_err_um = std::max({s.max_err_um, eg, ec});
    EXPECT_LE(std::max(eg, ec), kToleranceUm)
        << "valid with groove " << i32(v, reg::groove_offset_um) << " um, calibration "
        << i32(v, reg::calibration_offset_um) << " um (" << (kind.empty() ? "no fault" : kind) << ")";
}

// Polls the registers every ~10 ms from the first valid read `first` through the
// fault windows until valid has been back for half a second after `faults_over`
// (15 s at most), counting what it sees by fault kind. Fatal failure when the
// daemon dies, the Modbus server stops answering, the heartbeat sticks for 1 s,
// /healthz (every 500 ms) does not answer, or a stale result is valid.
struct FaultPoll {
    int checks = 0;
    std::optional<Clock::time_point> valid_again;  // first valid read after faults_over

    void run(Daemon& d, MockPlc& plc, const std::vector<Window>& windows, Clock::time_point faults_over,
             const std::vector<std::uint16_t>& first, std::map<std::string, Seen>& seen) {
        int failed_reads = 0;
        std::uint16_t last_hb = first[reg::heartbeat];
        auto last_hb_change = Clock::now();
        auto next_health = Clock::now();
        const auto deadline = faults_over + 15s;
        while (Clock::now() < deadline) {
            std::this_thread::sleep_for(10ms);
            const auto now = Clock::now();
            ASSERT_TRUE(d.proc.running()) << "seamtrackd died\n" << d.proc.log();
            const auto r = plc.read_all();
            if (!r) {
                ASSERT_LT(++failed_reads, 5) << "the Modbus server stopped answering";
                continue;
            }
            failed_reads = 0;
            ++checks;
            const auto& v = *r;
            if (v[reg::heartbeat] != last_hb) {
                last_hb = v[reg::heartbeat];
                last_hb_change = now;
            }
            ASSERT_LT(now - last_hb_change, 1s) << "heartbeat register stuck";
            const std::string kind = kind_at(windows, now);
            ASSERT_NO_FATAL_FAILURE(note_read(v, kind, seen[kind]));
            if (bit(v, sb::valid) && now > faults_over && !valid_again) valid_again = now;
            if (now >= next_health) {
                next_health = now + 500ms;
                const auto h = d.get("/healthz");
                ASSERT_TRUE(h) << "/healthz does not answer";
                EXPECT_EQ(h->status, 200) << h->body;
            }
            if (valid_again && now > *valid_again + 500ms) break;  // recovered: half a second more of checks
        }
    }
};

// Runs the camera process with `sc`, the daemon against it, polls until the
// faults are over and valid is back (or a bound passes), checks the invariants.
void run_scenario(const std::string& name, const FaultScenario& sc, ScenarioResult& out) {
    auto& [seen, metrics_after, status_after, recovery_ms] = out;
    const std::string dir = temp_dir(name);
    write_file(dir + "/camera.yaml", kConfig);
    ChildProcess camera(simcam_argv(dir + "/camera.yaml", sc), dir + "/camera.log");
    ASSERT_TRUE(wait_for([&] { return camera.log().find("serving") != std::string::npos; }, 15s, 10ms)) << camera.log();
    const auto served = Clock::now();  // the fault schedule counts from here (within ~10 ms)
    const std::vector<Window> windows = fault_windows(served, sc);
    const auto faults_over = windows.back().end + 100ms;  // +100 ms: schedule vs our clock

    Daemon d(name + "-daemon", kConfig);
    ASSERT_TRUE(d.wait_http(20s)) << d.proc.log();
    MockPlc plc(d.modbus_port);
    ASSERT_TRUE(wait_for([&] { return plc.connect(); }, 5s));
    std::optional<std::vector<std::uint16_t>> r;
    ASSERT_TRUE(wait_for([&] { r = plc.read_all(); return r && bit(*r, sb::valid); }, 20s, 20ms))
        << "never valid before the faults\n" << d.proc.log();
    if (Clock::now() > windows.front().begin)
        std::printf("[ note ] the daemon became valid only after the first fault window began\n");

    FaultPoll poll;
    ASSERT_NO_FATAL_FAILURE(poll.run(d, plc, windows, faults_over, *r, seen));
    ASSERT_TRUE(poll.valid_again) << "not valid again within 15 s of the last fault window\n" << d.proc.log();
    recovery_ms = std::chrono::duration<double, std::milli>(*poll.valid_again - windows.back().end).count();
    EXPECT_GT(poll.checks, 500) << "too few register reads to mean anything";
    EXPECT_NE(camera.log().find("fault window " + std::to_string(sc.kinds.size())), std::string::npos)
        << camera.log();

    std::this_thread::sleep_for(300ms);  // metrics refresh every 100 ms
    const auto m = d.get("/metrics");
    ASSERT_TRUE(m);
    metrics_after = m->body;
    const auto st = d.get("/status");
    ASSERT_TRUE(st);
    status_after = nlohmann::json::parse(st->body);
    write_file(artifact_dir() + "/" + name + "_metrics.txt", metrics_after);

    const auto ds = d.proc.stop(SIGTERM, 10s);
    ASSERT_TRUE(ds) << "seamtrackd did not exit within 10 s of SIGTERM";
    EXPECT_TRUE(WIFEXITED(*ds));
    EXPECT_EQ(WEXITSTATUS(*ds), 0) << d.proc.log();
    const auto cs = camera.stop(SIGTERM, 10s);
    ASSERT_TRUE(cs) << "seamtrack simcam did not stop on SIGTERM";
    EXPECT_EQ(WEXITSTATUS(*cs), 0) << camera.log();
}

void print_seen(const char* what, const std::map<std::string, Seen>& seen) {
    for (const auto& [k, s] : seen)
        std::printf("[ measured ] %s %-12s: %5d reads, %5d valid (%.0f %%), max error of the valid %.0f um; "
                    "status bits fault %d, stale %d, camera_connected %d\n",
                    what, k.empty() ? "(no fault)" : k.c_str(), s.reads, s.valid,
                    s.reads ? 100.0 * s.valid / s.reads : 0.0, s.max_err_um, s.fault, s.stale, s.connected);
}

}  // namespace

TEST(SeamtrackdCameraFault, WrongSizeWrongFormatAndIncompleteFramesNeverGiveAStaleOrWrongValidResult) {
    const FaultScenario sc{{"wrong-size", "wrong-format", "incomplete"}, 6000, 3000, 1500, {"--fault-loss-ratio", "0.05"}};
    ScenarioResult result;
    run_scenario("camfault-wire", sc, result);
    if (HasFatalFailure()) return;
    auto& [seen, metrics, status, recovery_ms] = result;
    print_seen("wire faults", seen);
    const double rejected = metric(metrics, "seamtrack_camera_errors_total{kind=\"rejected\"}");
    const double stream = metric(metrics, "seamtrack_camera_errors_total{kind=\"stream\"}");
    const double missing = metric(metrics, "seamtrack_camera_errors_total{kind=\"missing\"}");
    const double dropped = metric(metrics, "seamtrack_frames_dropped_total{reason=\"camera\"}");
    const double timeouts = metric(metrics, "seamtrack_camera_errors_total{kind=\"timeout\"}");
    const double reconnects = metric(metrics, "seamtrack_camera_reconnects_total");
    std::printf("[ measured ] wire faults: metrics rejected %.0f, stream %.0f, missing %.0f, dropped{camera} %.0f, "
                "timeout %.0f, reconnects %.0f; /status camera.dropped %s, last_error \"%s\"; valid again %.0f ms "
                "after the last window\n",
                rejected, stream, missing, dropped, timeouts, reconnects, status["camera"]["dropped"].dump().c_str(),
                status["camera"]["last_error"].get<std::string>().c_str(), recovery_ms);
    // Two windows of 1.5 s at 30 frames/s of refused frames, one of incomplete ones.
    EXPECT_GE(rejected, 40) << "wrong size / format frames not counted";
    EXPECT_GE(stream, 10) << "incomplete buffers not counted";
    EXPECT_GE(status["camera"]["dropped"].get<double>(), rejected + stream);
    EXPECT_LE(dropped, rejected + stream + missing);
    // While only refused frames arrive nothing can be valid for long: at most the stale limit's worth.
    for (const char* k : {"wrong-size", "wrong-format"}) {
        EXPECT_LT(seen[k].valid, seen[k].reads / 4) << k << ": valid during a window of refused frames";
        // And the PLC is told why: fault (camera delivers only unusable frames), not merely stale.
        EXPECT_GT(seen[k].fault, seen[k].reads / 2) << k << ": fault bit not set while every frame is refused";
    }
    EXPECT_GT(seen[""].valid, seen[""].reads / 2) << "mostly valid outside the fault windows";
    EXPECT_LT(recovery_ms, 5000) << "valid again only " << recovery_ms << " ms after the faults";
}

TEST(SeamtrackdCameraFault, CorruptPixelsNeverGiveAConfidentWrongOffset) {
    const FaultScenario sc{{"noise", "black", "saturated", "truncated"}, 6000, 2000, 1000, {}};
    ScenarioResult result;
    run_scenario("camfault-pixels", sc, result);
    if (HasFatalFailure()) return;
    auto& [seen, metrics, status, recovery_ms] = result;
    print_seen("corrupt pixels", seen);
    std::printf("[ measured ] corrupt pixels: valid again %.0f ms after the last window; rejected %.0f\n", recovery_ms,
                metric(metrics, "seamtrack_camera_errors_total{kind=\"rejected\"}"));
    // A frame of noise, black or saturated pixels holds no lines: after the stale limit nothing is valid.
    for (const char* k : {"noise", "black", "saturated"}) {
        EXPECT_GE(seen[k].reads, 50) << k;
        EXPECT_LT(seen[k].valid, seen[k].reads / 4) << k << ": valid on frames without a plate";
    }
    EXPECT_GT(seen[""].valid, seen[""].reads / 2);
    EXPECT_LT(recovery_ms, 5000);
}
