// seamtrackd end to end on its default camera, the simulated GigE camera (an
// Aravis fake camera in the process, real GVSP on loopback), with a scene
// whose truth is known: a mock PLC reads the registers, promtool checks the
// metrics, the snapshot decodes, /status answers; SIGTERM ends it with exit 0.
#include <gtest/gtest.h>

#include <cmath>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "daemon_test_support.hpp"

using namespace seamtrack::test;
namespace reg = protocol::reg;
namespace sb = protocol::status_bit;

namespace {

constexpr double kGrooveTruthUm = 18000, kCalibrationTruthUm = -17000;
constexpr double kToleranceUm = 100;  // 0.1 mm, about 0.65 px at this scale

bool promtool_available() { return std::system("promtool --version > /dev/null 2>&1") == 0; }

// A valid result, then a run of 20 consecutive reads (every 50 ms) against the truth.
void expect_registers_show_the_truth(Daemon& d, MockPlc& plc) {
    std::optional<std::vector<std::uint16_t>> r;
    ASSERT_TRUE(wait_for([&] { r = plc.read_all(); return r && bit(*r, sb::valid); }, 20s, 50ms))
        << "no valid result; status " << (r ? (*r)[0] : -1) << "\n" << d.proc.log();
    std::uint32_t first_seq = u32(*r, reg::sequence), last_seq = first_seq;
    int valid_reads = 0;
    double worst_groove_um = 0, worst_cal_um = 0;
    int last_fps_x100 = 0;
    for (int i = 0; i < 20; ++i) {
        std::this_thread::sleep_for(50ms);
        r = plc.read_all();
        ASSERT_TRUE(r);
        const std::uint16_t st = (*r)[reg::status];
        EXPECT_TRUE(st & sb::camera_connected);
        EXPECT_FALSE(st & sb::fault);
        if (!(st & sb::valid)) continue;
        ++valid_reads;
        EXPECT_TRUE(st & sb::tracking) << "status " << st;
        worst_groove_um = std::max(worst_groove_um, std::abs(i32(*r, reg::groove_offset_um) - kGrooveTruthUm));
        worst_cal_um = std::max(worst_cal_um, std::abs(i32(*r, reg::calibration_offset_um) - kCalibrationTruthUm));
        EXPECT_NEAR(i32(*r, reg::groove_offset_um), kGrooveTruthUm, kToleranceUm);
        EXPECT_NEAR(i32(*r, reg::calibration_offset_um), kCalibrationTruthUm, kToleranceUm);
        EXPECT_NEAR(i32(*r, reg::spacing_um), 35000, 2 * kToleranceUm);
        EXPECT_GE((*r)[reg::confidence_groove], 5000);
        EXPECT_LT((*r)[reg::age_ms], 200);
        // The rate is never above the camera's 30 frames/s (how close to 30 it gets depends
        // on the machine and the build: not asserted). Under TSan the frames arrive in
        // bursts and the one-second window reads up to 36: a timing bound, release only.
        if (kTimingMeaningful) {
            EXPECT_LT((*r)[reg::fps_x100], 3300);
        }
        last_fps_x100 = (*r)[reg::fps_x100];
        last_seq = u32(*r, reg::sequence);
    }
    EXPECT_GE(valid_reads, 18);
    EXPECT_GT(last_fps_x100, 0) << "after a second of frames a rate must be reported";
    std::printf("[ measured ] %d valid reads of 20; worst error vs truth: groove %.0f um, calibration %.0f um\n",
                valid_reads, worst_groove_um, worst_cal_um);
    EXPECT_GT(last_seq, first_seq) << "the sequence must advance with every new frame";
}

// PLC commands reach the service: heartbeat echoed, a re-detect request honoured.
void expect_commands_reach_the_service(MockPlc& plc) {
    ASSERT_EQ(plc.write(reg::cmd_plc_heartbeat, 4242), 1);
    ASSERT_EQ(plc.write(reg::cmd_force_redetect, 1), 1);
    EXPECT_TRUE(wait_for(
        [&] {
            const auto r = plc.read_all();
            return r && (*r)[reg::plc_heartbeat_echo] == 4242;
        },
        2s));
}

// /metrics passes promtool and carries the service's families.
void expect_metrics_pass_promtool(Daemon& d) {
    auto metrics = d.get("/metrics");
    ASSERT_TRUE(metrics);
    EXPECT_EQ(metrics->status, 200);
    EXPECT_NE(metrics->header("content-type").find("text/plain"), std::string::npos);
    for (const char* name : {"seamtrack_frames_processed_total", "seamtrack_capture_to_registers_seconds_bucket",
                             "seamtrack_engine_stage_seconds_bucket{stage=\"search\"", "seamtrack_result_valid 1",
                             "seamtrack_camera_connected 1", "seamtrack_modbus_clients 1"})
        EXPECT_NE(metrics->body.find(name), std::string::npos) << name;
    const std::string metrics_file = artifact_dir() + "/e2e_metrics.txt";
    write_file(metrics_file, metrics->body);
    if (promtool_available())
        EXPECT_EQ(std::system(("promtool check metrics < " + metrics_file).c_str()), 0) << metrics->body;
    else
        ADD_FAILURE() << "promtool (Debian package prometheus) is not installed";
}

// /snapshot.jpg decodes to a full frame.
void expect_snapshot_decodes(Daemon& d) {
    auto snap = d.get("/snapshot.jpg");
    ASSERT_TRUE(snap);
    EXPECT_EQ(snap->status, 200);
    EXPECT_EQ(snap->header("content-type"), "image/jpeg");
    const std::vector<unsigned char> bytes(snap->body.begin(), snap->body.end());
    const cv::Mat img = cv::imdecode(bytes, cv::IMREAD_COLOR);
    ASSERT_FALSE(img.empty());
    EXPECT_EQ(img.cols, 768);
    EXPECT_EQ(img.rows, 576);
}

// /status tells the same story; /healthz, an unknown path and the live page answer.
void expect_status_and_pages(Daemon& d) {
    auto status = d.get("/status");
    ASSERT_TRUE(status);
    EXPECT_EQ(status->status, 200);
    const auto j = nlohmann::json::parse(status->body);
    EXPECT_EQ(j["camera"]["kind"], "sim");
    EXPECT_EQ(j["camera"]["state"], "streaming");
    EXPECT_TRUE(j["camera"]["connected"].get<bool>());
    EXPECT_GE(j["plc"]["clients"].get<int>(), 1);
    EXPECT_FALSE(j["engine"]["stalled"].get<bool>());
    EXPECT_TRUE(j["history"].is_array());
    EXPECT_FALSE(j["version"].get<std::string>().empty());
    if (j["valid"].get<bool>()) {
        EXPECT_NEAR(j["groove"]["offset_mm"].get<double>(), 18.0, kToleranceUm / 1000);
        EXPECT_NEAR(j["calibration"]["offset_mm"].get<double>(), -17.0, kToleranceUm / 1000);
    }
    EXPECT_EQ(d.get("/healthz")->status, 200);
    EXPECT_EQ(d.get("/nope")->status, 404);
    const auto page = d.get("/");
    ASSERT_TRUE(page);
    EXPECT_NE(page->body.find("snapshot"), std::string::npos);
}

}  // namespace

// One daemon through its channels in turn; a phase that cannot go on (a fatal
// failure inside it) ends the test there, as one long body would.
TEST(SeamtrackdEndToEnd, SimulatedCameraToPlcMetricsSnapshotAndStatus) {
    Daemon d("e2e", kStillSceneYaml);
    ASSERT_TRUE(d.wait_http(20s)) << d.proc.log();

    MockPlc plc(d.modbus_port);
    ASSERT_TRUE(wait_for([&] { return plc.connect(); }, 5s)) << d.proc.log();

    ASSERT_NO_FATAL_FAILURE(expect_registers_show_the_truth(d, plc));
    ASSERT_NO_FATAL_FAILURE(expect_commands_reach_the_service(plc));
    ASSERT_NO_FATAL_FAILURE(expect_metrics_pass_promtool(d));
    ASSERT_NO_FATAL_FAILURE(expect_snapshot_decodes(d));
    ASSERT_NO_FATAL_FAILURE(expect_status_and_pages(d));

    // SIGTERM: clean exit 0, quickly.
    const auto st = d.proc.stop(SIGTERM, 10s);
    ASSERT_TRUE(st) << "seamtrackd did not exit within 10 s of SIGTERM";
    EXPECT_TRUE(WIFEXITED(*st)) << d.proc.log();
    EXPECT_EQ(WEXITSTATUS(*st), 0) << d.proc.log();
    EXPECT_NE(d.proc.log().find("stopped cleanly"), std::string::npos);
}

TEST(SeamtrackdEndToEnd, RefusesABadConfigNamingTheKey) {
    const std::string dir = temp_dir("badcfg");
    write_file(dir + "/bad.yaml", "geometry:\n  focal_px: -3\n");
    ChildProcess p({bin_dir() + "/seamtrackd", "--config", dir + "/bad.yaml"}, dir + "/log.txt");
    const auto st = p.stop(0, 10s);  // no signal: it must exit by itself
    ASSERT_TRUE(st) << "seamtrackd kept running with a bad config";
    EXPECT_EQ(WEXITSTATUS(*st), 2);
    EXPECT_NE(p.log().find("geometry.focal_px"), std::string::npos) << p.log();
}

TEST(SeamtrackdEndToEnd, RefusesAPortInUse) {
    // Something already listens on the Modbus port: start fails at once, exit 2, naming the address.
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a = loopback_address(0);
    socklen_t len = sizeof a;
    ASSERT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
    ASSERT_EQ(::listen(fd, 1), 0);
    ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
    const std::string port = std::to_string(ntohs(a.sin_port));
    const std::string dir = temp_dir("portinuse");
    ChildProcess p({bin_dir() + "/seamtrackd", "--camera", "file:/nonexistent-but-never-opened", "--modbus-listen",
                    "127.0.0.1:" + port, "--http-listen", "127.0.0.1:" + std::to_string(free_port())},
                   dir + "/log.txt");
    const auto st = p.stop(0, 10s);
    ::close(fd);
    ASSERT_TRUE(st) << "seamtrackd kept running without its Modbus port";
    EXPECT_EQ(WEXITSTATUS(*st), 2);
    EXPECT_NE(p.log().find(port), std::string::npos) << p.log();
}
