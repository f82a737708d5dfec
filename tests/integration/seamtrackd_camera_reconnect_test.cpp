// The real-camera path: seamtrackd streams from Debian's arv-fake-gv-camera-0.8
// running as a separate process on 127.0.0.1 (a real GigE Vision device on
// loopback). The camera process is killed: within 1 s the registers say "camera
// not connected, not valid" and /status says the camera is not streaming. The
// camera is started again: the service reconnects by itself and frames flow.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "daemon_test_support.hpp"

using namespace seamtrack::test;
namespace reg = protocol::reg;
namespace sb = protocol::status_bit;

namespace {

// The fake camera serves 512x512 Mono8 (a moving ramp, no lines): the engine
// geometry must match it, or every frame is refused as the wrong size.
const char* kGigEConfig = R"(
camera:
  source: 127.0.0.1
geometry: { focal_px: 1700, cx: 255.5, cy: 255.5, height_mm: 260, pitch_deg: 0, width: 512, height: 512 }
)";

std::string fake_camera() {
    return std::system("command -v arv-fake-gv-camera-0.8 > /dev/null 2>&1") == 0 ? "arv-fake-gv-camera-0.8" : "";
}

struct Flow {
    bool connected_bit = false, valid_bit = false;
    std::uint32_t sequence = 0;
};

std::optional<Flow> read_flow(MockPlc& plc) {
    auto r = plc.read_all();
    if (!r) return std::nullopt;
    return Flow{bit(*r, sb::camera_connected), bit(*r, sb::valid), u32(*r, reg::sequence)};
}

// Frames are flowing: the camera bit is set and the sequence advances.
bool frames_flow(MockPlc& plc, std::chrono::milliseconds timeout) {
    return wait_for(
        [&] {
            auto a = read_flow(plc);
            if (!a || !a->connected_bit) return false;
            std::this_thread::sleep_for(150ms);
            auto b = read_flow(plc);
            return b && b->connected_bit && b->sequence != a->sequence;
        },
        timeout, 50ms);
}

}  // namespace

TEST(SeamtrackdCameraReconnect, SeparateFakeGigECameraKilledAndRestarted) {
    const std::string exe = fake_camera();
    ASSERT_FALSE(exe.empty()) << "arv-fake-gv-camera-0.8 not on PATH (Debian aravis-tools, installed by scripts/setup.sh)";
    const std::string dir = temp_dir("reconnect-cam");
    auto camera = std::make_unique<ChildProcess>(std::vector<std::string>{exe, "-i", "127.0.0.1"}, dir + "/camera1.log");
    std::this_thread::sleep_for(300ms);
    ASSERT_TRUE(camera->running()) << camera->log();

    Daemon d("reconnect", kGigEConfig);
    ASSERT_TRUE(d.wait_http(20s)) << d.proc.log();
    MockPlc plc(d.modbus_port);
    ASSERT_TRUE(wait_for([&] { return plc.connect(); }, 5s));
    ASSERT_TRUE(frames_flow(plc, 20s)) << "no frames from the fake camera\n" << d.proc.log();

    // Kill the camera process: the service must say so within 1 s.
    const auto killed_at = std::chrono::steady_clock::now();
    camera->kill_now();
    bool regs_down = false, status_down = false;
    std::chrono::milliseconds regs_ms{-1}, status_ms{-1};
    wait_for(
        [&] {
            const auto since = std::chrono::duration_cast<std::chrono::milliseconds>(
                std::chrono::steady_clock::now() - killed_at);
            if (!regs_down) {
                auto f = read_flow(plc);
                if (f && !f->connected_bit && !f->valid_bit) {
                    regs_down = true;
                    regs_ms = since;
                }
            }
            if (!status_down) {
                auto s = d.get("/status");
                if (s && s->status == 200) {
                    const auto j = nlohmann::json::parse(s->body);
                    if (!j["camera"]["connected"].get<bool>() && j["camera"]["state"] != "streaming" &&
                        !j["valid"].get<bool>()) {
                        status_down = true;
                        status_ms = since;
                    }
                }
            }
            return regs_down && status_down;
        },
        3s, 20ms);
    ASSERT_TRUE(regs_down) << "registers still say camera connected after 3 s\n" << d.proc.log();
    ASSERT_TRUE(status_down) << "/status still says streaming after 3 s\n" << d.proc.log();
    EXPECT_LT(regs_ms.count(), 1000) << "camera bit dropped after " << regs_ms.count() << " ms";
    EXPECT_LT(status_ms.count(), 1000) << "status said disconnected after " << status_ms.count() << " ms";
    std::printf("[ measured ] kill -> registers not connected: %lld ms, /status not streaming: %lld ms\n",
                static_cast<long long>(regs_ms.count()), static_cast<long long>(status_ms.count()));

    // Restart the camera: the service reconnects on its own.
    const auto restarted_at = std::chrono::steady_clock::now();
    camera = std::make_unique<ChildProcess>(std::vector<std::string>{exe, "-i", "127.0.0.1"}, dir + "/camera2.log");
    ASSERT_TRUE(frames_flow(plc, 30s)) << "no frames after the camera came back\n" << d.proc.log();
    std::printf("[ measured ] restart -> frames flowing again: %.1f s\n",
                std::chrono::duration<double>(std::chrono::steady_clock::now() - restarted_at).count());
    auto s = d.get("/status");
    ASSERT_TRUE(s);
    const auto j = nlohmann::json::parse(s->body);
    EXPECT_EQ(j["camera"]["state"], "streaming");
    EXPECT_GE(j["camera"]["reconnects"].get<int>(), 1);
    auto m = d.get("/metrics");
    ASSERT_TRUE(m);
    EXPECT_EQ(m->body.find("seamtrack_camera_reconnects_total 0"), std::string::npos);

    const auto st = d.proc.stop(SIGTERM, 10s);
    ASSERT_TRUE(st);
    EXPECT_EQ(WEXITSTATUS(*st), 0) << d.proc.log();
}
