// What the GigE source tests (sources_camera_test, sources_fault_test) share: the
// receive path they use and the Aravis shutdown after the binary's last test.
#pragma once

#include <gtest/gtest.h>

#include <cstdlib>

#include "service/sources/aravis_runtime.hpp"
#include "service/sources/gige_camera_source.hpp"
#include "service/sources/simulated_camera.hpp"
#include "tests/support/vision_scenes.hpp"

namespace seamtrack::test {

// arv_shutdown() once, after every test of the binary (each file registers one:
// AddGlobalTestEnvironment(new AravisEnv)).
class AravisEnv : public ::testing::Environment {
public:
    void TearDown() override { service::aravis_shutdown_at_exit(); }
};

// SEAMTRACK_SOURCES_UDP=1 runs every camera test with the plain UDP socket
// receive path (the raw packet socket path is very slow under TSan).
inline bool use_packet_socket() { return std::getenv("SEAMTRACK_SOURCES_UDP") == nullptr; }

// A client of the camera on 127.0.0.1 (the tests' fake or simulated one), on that path.
inline service::GigECameraConfig loopback_camera_config() {
    service::GigECameraConfig cfg;
    cfg.address = "127.0.0.1";
    cfg.packet_socket = use_packet_socket();
    return cfg;
}

// The simulated camera serving a centred w x h scene, `ring_frames` of them at `fps`,
// received on that path.
inline service::SimulatedCameraConfig sim_camera_config(int w, int h, double fps, int ring_frames) {
    service::SimulatedCameraConfig cfg;
    cfg.camera.packet_socket = use_packet_socket();
    cfg.scene = centred_scene(w, h);
    cfg.frame_rate_hz = fps;
    cfg.ring_frames = ring_frames;
    return cfg;
}

}  // namespace seamtrack::test
