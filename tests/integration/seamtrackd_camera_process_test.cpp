// seamtrackd on the GigE path to a camera in another process that shows real
// seam lines (`seamtrack simcam`, the simulated camera served alone): the
// valid bit is up while the camera streams; the camera process is killed:
// within 1 s the valid bit drops and /status says the camera is not streaming;
// the camera comes back: the service reconnects by itself and is valid again.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "daemon_test_support.hpp"

using namespace seamtrack::test;
namespace reg = protocol::reg;
namespace sb = protocol::status_bit;

namespace {

// The same file configures the camera process (simulation + geometry) and the
// service (camera.source: the camera's address; the same geometry).
const char* kConfig = R"(
camera: { source: 127.0.0.1 }
simulation: { frame_rate_hz: 30, ring_frames: 16, wobble_mm: 0, seed: 5 }
geometry: { focal_px: 1700, cx: 383.5, cy: 287.5, height_mm: 260, pitch_deg: 0, width: 768, height: 576 }
)";

bool valid_now(MockPlc& plc) {
    auto r = plc.read_all();
    return r && bit(*r, sb::valid) && bit(*r, sb::camera_connected);
}

}  // namespace

TEST(SeamtrackdCameraProcess, ValidBitDropsWithinASecondOfTheCameraDyingAndComesBack) {
    const std::string dir = temp_dir("camproc");
    write_file(dir + "/camera.yaml", kConfig);
    const std::vector<std::string> cam_argv{bin_dir() + "/seamtrack", "simcam", "--config", dir + "/camera.yaml"};
    auto camera = std::make_unique<ChildProcess>(cam_argv, dir + "/camera1.log");
    ASSERT_TRUE(wait_for([&] { return camera->log().find("serving") != std::string::npos; }, 15s)) << camera->log();

    Daemon d("camproc-daemon", kConfig);
    ASSERT_TRUE(d.wait_http(20s)) << d.proc.log();
    MockPlc plc(d.modbus_port);
    ASSERT_TRUE(wait_for([&] { return plc.connect(); }, 5s));
    ASSERT_TRUE(wait_for([&] { return valid_now(plc); }, 20s, 50ms)) << d.proc.log();
    auto r = plc.read_all();
    ASSERT_TRUE(r);
    EXPECT_NEAR(i32(*r, reg::groove_offset_um), 18000, 100);  // -17 + 35 mm

    const auto killed_at = std::chrono::steady_clock::now();
    camera->kill_now();
    std::chrono::milliseconds valid_drop{-1}, status_drop{-1};
    wait_for(
        [&] {
            const auto since = std::chrono::duration_cast<std::chrono::milliseconds>(
                std::chrono::steady_clock::now() - killed_at);
            if (valid_drop.count() < 0 && !valid_now(plc)) valid_drop = since;
            if (status_drop.count() < 0) {
                auto s = d.get("/status");
                if (s && s->status == 200) {
                    const auto j = nlohmann::json::parse(s->body);
                    if (j["camera"]["state"] != "streaming" && !j["camera"]["connected"].get<bool>())
                        status_drop = since;
                }
            }
            return valid_drop.count() >= 0 && status_drop.count() >= 0;
        },
        3s, 10ms);
    ASSERT_GE(valid_drop.count(), 0) << "valid bit still up 3 s after the camera died";
    ASSERT_GE(status_drop.count(), 0) << "/status still says streaming 3 s after the camera died";
    EXPECT_LT(valid_drop.count(), 1000);
    EXPECT_LT(status_drop.count(), 1000);
    r = plc.read_all();
    ASSERT_TRUE(r);
    EXPECT_EQ(i32(*r, reg::groove_offset_um), INT32_MIN) << "no offset without a camera";
    std::printf("[ measured ] camera killed -> valid bit 0 after %lld ms, /status not streaming after %lld ms\n",
                static_cast<long long>(valid_drop.count()), static_cast<long long>(status_drop.count()));

    const auto restarted_at = std::chrono::steady_clock::now();
    camera = std::make_unique<ChildProcess>(cam_argv, dir + "/camera2.log");
    ASSERT_TRUE(wait_for([&] { return valid_now(plc); }, 30s, 50ms))
        << "not valid again after the camera came back\n" << d.proc.log();
    std::printf("[ measured ] camera restarted -> valid again after %.1f s\n",
                std::chrono::duration<double>(std::chrono::steady_clock::now() - restarted_at).count());

    const auto st = d.proc.stop(SIGTERM, 10s);
    ASSERT_TRUE(st);
    EXPECT_EQ(WEXITSTATUS(*st), 0) << d.proc.log();
    const auto cst = camera->stop(SIGTERM, 10s);
    ASSERT_TRUE(cst) << "seamtrack simcam did not stop on SIGTERM";
    EXPECT_EQ(WEXITSTATUS(*cst), 0) << camera->log();
}
