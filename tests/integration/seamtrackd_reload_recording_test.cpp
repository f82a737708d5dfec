// seamtrackd faults around its files: the configuration file changed to invalid
// values and reloaded (SIGHUP), the snapshot folder unwritable, and the disk
// under the snapshot folder full (a real tmpfs of its own, in a private mount
// namespace). In each the service must keep steering: results stay valid and
// fresh, the fault is counted in /metrics and shown in /status, nothing
// crashes, and it recovers when the cause goes away.
#include <gtest/gtest.h>

#include <csignal>
#include <regex>

#include <nlohmann/json.hpp>

#include "daemon_test_support.hpp"

using namespace seamtrack::test;
namespace reg = protocol::reg;
namespace sb = protocol::status_bit;

namespace {

// Over `span`, every read of the registers is answered, valid results keep
// coming with a rising sequence, and none is valid while older than the stale limit.
void expect_steering_goes_on(MockPlc& plc, std::chrono::milliseconds span, const std::string& when) {
    const auto end = std::chrono::steady_clock::now() + span;
    std::uint32_t first = 0, last = 0;
    int reads = 0, valid = 0;
    while (std::chrono::steady_clock::now() < end) {
        const auto r = plc.read_all();
        ASSERT_TRUE(r.has_value()) << when << ": a Modbus read failed";
        ++reads;
        if (bit(*r, sb::valid)) {
            ++valid;
            EXPECT_LE((*r)[reg::age_ms], (*r)[reg::stale_limit_ms]) << when << ": valid but stale";
            const std::uint32_t seq = u32(*r, reg::sequence);
            if (first == 0) first = seq;
            EXPECT_GE(seq, last) << when << ": sequence went backwards";
            last = seq;
        }
        std::this_thread::sleep_for(20ms);
    }
    EXPECT_GT(valid, reads * 8 / 10) << when << ": only " << valid << " of " << reads << " reads valid";
    EXPECT_GT(last, first) << when << ": results stopped coming";
}

}  // namespace

TEST(SeamtrackdReload, InvalidConfigurationIsRefusedAndTheServiceRunsOn) {
    Daemon d("reload", kStillSceneYaml);
    MockPlc plc(d.modbus_port);
    ASSERT_NO_FATAL_FAILURE(wait_valid_result(d, plc));
    const std::string file = d.dir + "/seamtrack.yaml";
    const pid_t pid = d.proc.pid();

    struct Bad {
        const char* what;
        std::string text;   // "" = delete the file
        const char* named;  // must appear in the refusal
    };
    const std::vector<Bad> cases{
        {"a value out of range", std::regex_replace(std::string(kStillSceneYaml), std::regex("focal_px: 1700"), "focal_px: -3"),
         "geometry.focal_px"},
        {"an unknown key", std::string(kStillSceneYaml) + "modbus:\n  stale_limit_msec: 100\n", "stale_limit_msec"},
        {"YAML that does not parse", "camera: [sim\n", "seamtrack.yaml"},
        {"a wrong type", std::string(kStillSceneYaml) + "recording:\n  keep: many\n", "recording.keep"},
        {"the file removed", "", "seamtrack.yaml"},
    };
    int refused = 0;
    for (const Bad& c : cases) {
        SCOPED_TRACE(c.what);
        if (c.text.empty())
            fs::remove(file);
        else
            write_file(file, c.text);
        ASSERT_EQ(::kill(pid, SIGHUP), 0);
        ++refused;
        ASSERT_TRUE(wait_for([&] {
            return metric(d.http_port, "seamtrack_config_reloads_total{result=\"refused\"}") == refused;
        }, 5s, 20ms)) << d.proc.log();
        EXPECT_EQ(metric(d.http_port, "seamtrack_config_last_reload_ok"), 0);
        const auto s = fetch_status(d.http_port);
        ASSERT_TRUE(s.has_value());
        const std::string err = (*s)["config"]["last_reload_error"].get<std::string>();
        EXPECT_NE(err.find(c.named), std::string::npos) << err;
        EXPECT_NE(d.proc.log().find("configuration reload refused"), std::string::npos);
        EXPECT_TRUE(d.proc.running());
        expect_steering_goes_on(plc, 600ms, c.what);
    }

    // A valid file again: the reloadable keys apply now, the others are named as waiting for a restart.
    const std::string rec = d.dir + "/snapshots";
    write_file(file, std::regex_replace(std::string(kStillSceneYaml), std::regex("frame_rate_hz: 30"), "frame_rate_hz: 25") +
                         "recording:\n  dir: " + rec + "\n  every_ms: 200\n" + "log_level: debug\n");
    ASSERT_EQ(::kill(pid, SIGHUP), 0);
    ASSERT_TRUE(wait_for([&] { return metric(d.http_port, "seamtrack_config_reloads_total{result=\"applied\"}") == 1; },
                         5s, 20ms))
        << d.proc.log();
    EXPECT_EQ(metric(d.http_port, "seamtrack_config_last_reload_ok"), 1);
    const auto s = fetch_status(d.http_port);
    ASSERT_TRUE(s.has_value());
    EXPECT_EQ((*s)["config"]["last_reload_error"], "");
    EXPECT_EQ((*s)["config"]["restart_required"], nlohmann::json::array({"simulation.frame_rate_hz"}));
    ASSERT_TRUE(wait_for([&] { auto j = fetch_status(d.http_port); return j && (*j)["recording"]["written"] >= 2; }, 5s, 50ms))
        << "the recording turned on by the reload wrote nothing\n" << d.proc.log();
    EXPECT_NE(d.proc.log().find("needs a restart to take effect: simulation.frame_rate_hz"), std::string::npos);
    expect_steering_goes_on(plc, 600ms, "after the valid reload");

    const auto rc = d.proc.stop(SIGTERM, 10s);
    ASSERT_TRUE(rc.has_value()) << d.proc.log();
    EXPECT_EQ(*rc, 0) << d.proc.log();
}

TEST(SeamtrackdRecording, AnUnwritableSnapshotFolderIsReportedAndSteeringGoesOn) {
    const std::string base = temp_dir("unwritable");
    write_file(base + "/plain-file", "a file, not a folder\n");
    Daemon d("recording-unwritable", std::string(kStillSceneYaml) + "recording:\n  dir: " + base +
                                         "/plain-file/snapshots\n  every_ms: 200\n");
    ASSERT_TRUE(d.wait_http(20s)) << d.proc.log();
    MockPlc plc(d.modbus_port);
    ASSERT_TRUE(wait_for([&] { return plc.connect(); }, 5s));
    ASSERT_TRUE(wait_for([&] { auto r = plc.read_all(); return r && bit(*r, sb::valid); }, 20s, 50ms)) << d.proc.log();
    ASSERT_TRUE(wait_for([&] { return metric(d.http_port, "seamtrack_recording_snapshots_total{result=\"failed\"}") >= 3; },
                         5s, 50ms))
        << d.proc.log();
    EXPECT_EQ(metric(d.http_port, "seamtrack_recording_ok"), 0);
    EXPECT_EQ(metric(d.http_port, "seamtrack_recording_snapshots_total{result=\"written\"}"), 0);
    const auto s = fetch_status(d.http_port);
    ASSERT_TRUE(s.has_value());
    EXPECT_NE((*s)["recording"]["last_error"].get<std::string>().find("Not a directory"), std::string::npos);
    expect_steering_goes_on(plc, 1s, "snapshot folder unwritable");
    // One log line for the streak, not one per failed write.
    const std::string log = d.proc.log();
    std::size_t lines = 0;
    for (std::size_t p = log.find("recording: cannot"); p != std::string::npos; p = log.find("recording: cannot", p + 1))
        ++lines;
    EXPECT_EQ(lines, 1u) << log;
    const auto rc = d.proc.stop(SIGTERM, 10s);
    ASSERT_TRUE(rc.has_value());
    EXPECT_EQ(*rc, 0) << d.proc.log();
}

TEST(SeamtrackdRecording, ADiskFullIsReportedSteeringGoesOnAndWritesResumeWhenSpaceIsFreed) {
    // A 256 KiB tmpfs, filled before the service starts, in a mount namespace of its own.
    ASSERT_EQ(std::system("command -v unshare > /dev/null && command -v nsenter > /dev/null"), 0)
        << "unshare / nsenter missing (Debian util-linux, installed by scripts/setup.sh)";
    // What a machine may truly lack: the right to make a mount namespace.
    if (std::system("unshare -m true > /dev/null 2>&1") != 0)
        GTEST_SKIP() << "this machine cannot run unshare -m (needs CAP_SYS_ADMIN) for a private tmpfs";
    const std::string dir = temp_dir("diskfull");
    const std::string snaps = dir + "/snapshots";
    fs::create_directories(snaps);
    write_file(dir + "/seamtrack.yaml", std::string(kStillSceneYaml) + "recording:\n  dir: " + snaps + "\n  every_ms: 200\n");
    const std::uint16_t modbus_port = free_port(), http_port = free_port();
    const std::string inner = "mount -t tmpfs -o size=256k tmpfs " + shell_quote(snaps) +
                              " && { head -c 1048576 /dev/zero > " + shell_quote(snaps + "/fill") +
                              " 2>/dev/null; true; } && exec " + shell_quote(bin_dir() + "/seamtrackd") +
                              " --config " + shell_quote(dir + "/seamtrack.yaml") + " --modbus-listen 127.0.0.1:" +
                              std::to_string(modbus_port) + " --http-listen 127.0.0.1:" + std::to_string(http_port);
    ChildProcess proc;
    proc.start({"/usr/bin/unshare", "-m", "--propagation", "private", "/bin/sh", "-c", inner}, dir + "/seamtrackd.log");
    ASSERT_TRUE(wait_for([&] { return proc.running() && seamtrack::test::http::fetch(http_port, "/healthz").has_value(); }, 20s,
                         50ms))
        << proc.log();
    const std::string ns = "nsenter -t " + std::to_string(proc.pid()) + " -m ";

    MockPlc plc(modbus_port);
    ASSERT_TRUE(wait_for([&] { return plc.connect(); }, 5s));
    ASSERT_TRUE(wait_for([&] { auto r = plc.read_all(); return r && bit(*r, sb::valid); }, 20s, 50ms)) << proc.log();
    ASSERT_TRUE(wait_for([&] { return metric(http_port, "seamtrack_recording_snapshots_total{result=\"failed\"}") >= 3; },
                         5s, 50ms))
        << proc.log();
    EXPECT_EQ(metric(http_port, "seamtrack_recording_ok"), 0);
    auto s = fetch_status(http_port);
    ASSERT_TRUE(s.has_value());
    const std::string err = (*s)["recording"]["last_error"].get<std::string>();
    EXPECT_NE(err.find("No space left on device"), std::string::npos) << err;
    expect_steering_goes_on(plc, 1s, "disk full");
    // Nothing half-written left behind.
    EXPECT_EQ(std::system((ns + "sh -c " + shell_quote("ls -a " + snaps + " | grep -q tmp") + " 2>/dev/null").c_str()) == 0,
              false)
        << "a partial file stayed in the full folder";

    // Space freed: the next writes land.
    ASSERT_EQ(std::system((ns + "rm -f " + shell_quote(snaps + "/fill")).c_str()), 0);
    ASSERT_TRUE(wait_for([&] { return metric(http_port, "seamtrack_recording_snapshots_total{result=\"written\"}") >= 1; },
                         5s, 50ms))
        << proc.log();
    ASSERT_TRUE(wait_for([&] { return metric(http_port, "seamtrack_recording_ok") == 1; }, 2s, 50ms));
    EXPECT_NE(proc.log().find("snapshots are written again"), std::string::npos);
    EXPECT_TRUE(proc.running());
    const auto rc = proc.stop(SIGTERM, 10s);
    ASSERT_TRUE(rc.has_value()) << proc.log();
    EXPECT_EQ(*rc, 0) << proc.log();
}
