// The service's default camera: an Aravis fake GigE Vision camera served
// inside this process on `interface_address` (GVCP port 3956, real GVSP over
// loopback), showing pre-rendered synthetic plate scenes, plus a
// GigECameraSource that connects to it by IP, so the default run takes the
// same Aravis path as a real camera.
//
// Sizing and pacing: before any client connects, the fake camera's registers
// are written directly (SensorWidth/Height if the scene is larger than the
// 2048x2048 default sensor, Width, Height, PixelFormat = Mono8, and the frame
// period = 1e6 / frame_rate_hz us); the client additionally sets the same ROI
// and AcquisitionFrameRate through GenICam, and packet size 8192 on loopback
// (unless camera.packet_size says otherwise). The fake camera's own thread
// paces frames on the realtime clock (period aligned) and bursts each frame's
// packets.
//
// Ring: `ring_frames` frames are rendered at start() on 2 threads (or the
// given `images` are the ring, see SimulatedCameraConfig). Ring frame
// i is frame i of the scene loop (sim/scene_loop.hpp: the plate texture is the
// same in every ring frame, the lines sway by wobble_mm * sin(2 pi i / ring_frames),
// so the loop is seamless). The k-th frame the fake camera emits
// after start() (k = 0, 1, ...) carries ring frame k % ring_frames; frames lost
// on the way still advance k. ring_index() maps a delivered frame's camera id
// back to its ring frame.
//
// Fault injection (SimulatedCameraConfig::faults, `seamtrack simcam --fault`):
// for windows of `duration` every `period` (the first `start` after serve()),
// the camera misbehaves the way a real one does on the wire, through Aravis:
//   wrong-size    the fake camera's Width/Height registers are written (ROI
//                 changed behind the client's back): complete buffers of that
//                 size (a crop of the scene) arrive;
//   wrong-format  its PixelFormat register is written (default BayerRG8, same
//                 payload): complete frames of the scene in another format;
//   incomplete    its GVSP sender drops a share of the packets (ArvGvFakeCamera
//                 "gvsp-lost-ratio"): the receiver sees missing packets and
//                 hands out buffers with a failed status;
//   noise, black, saturated, truncated   the right size and format, but the
//                 pixels are not a plate (uniform noise, all 0, all 255, the
//                 bottom half 0 as a truncated frame would look).
// After a window the registers and the loss ratio are restored. Frames larger
// than the payload the fake camera allocated when acquisition started (a
// bigger ROI, a 16-bit format) cannot be sent by Aravis 0.8's fake camera (it
// sends nothing), so they are not offered.
#pragma once

#include <array>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "service/sources/frame_source.hpp"
#include "service/sources/gige_camera_source.hpp"
#include "sim/scene_generator.hpp"
#include "sim/scene_loop.hpp"

namespace seamtrack::service {

enum class CameraFault : std::uint8_t {
    kNone,
    kWrongSize,    // Width/Height registers changed (smaller ROI)
    kWrongFormat,  // PixelFormat register changed (same payload)
    kIncomplete,   // GVSP packets dropped by the sender
    kNoise,        // uniform random pixels
    kBlack,        // all 0
    kSaturated,    // all 255
    kTruncated,    // scene in the top half, bottom half 0
};
const char* to_string(CameraFault f);
// "wrong-size", "wrong-format", "incomplete", "noise", "black", "saturated",
// "truncated"; and the groups "corrupt" (noise, black, saturated, truncated),
// "mixed" (all seven); or a comma-separated list of these. nullopt if unknown.
std::optional<std::vector<CameraFault>> parse_camera_faults(std::string_view text);

struct FaultInjection {
    std::vector<CameraFault> kinds;          // one per window, cycled; empty = no faults
    std::chrono::milliseconds start{3000};   // serve() -> first window
    std::chrono::milliseconds period{3000};  // window start -> next window start
    std::chrono::milliseconds duration{1000};  // window length, <= period
    int windows = 0;                         // number of windows, 0 = unlimited
    double loss_ratio = 0.05;                // incomplete: share of GVSP packets not sent, (0, 1]
    int wrong_width = 512, wrong_height = 512;  // wrong-size: the ROI (<= the scene size)
    std::uint32_t wrong_pixel_format = 0x01080009;  // wrong-format: BayerRG8 (8 bit, same payload)
    bool enabled() const { return !kinds.empty(); }
    // Empty when usable, else why not (e.g. "fault duration must be > 0").
    std::string invalid_reason(int scene_width, int scene_height) const;
};

struct SimulatedCameraConfig {
    vision::SceneSpec scene;   // includes camera geometry incl. width/height
    std::uint64_t seed = 7;
    double frame_rate_hz = 30;
    int ring_frames = 48;
    double wobble_mm = 1.5;
    std::string interface_address = "127.0.0.1";
    std::string serial = "SEAMTRACK-SIM";
    GigECameraConfig camera;   // address, ROI, frame rate filled in by the source when unset
    FaultInjection faults;     // none by default
    // Given frames instead of rendered scenes (`seamtrack simcam --images`, e.g.
    // checkerboard views for `seamtrack calibrate --grab`'s tests): when not empty
    // the ring is these, in this order (ring_frames and wobble_mm unused), each
    // 8-bit grey of the scene's size (scene.camera.width x height).
    std::vector<cv::Mat> images;
};

// What the fault injector did so far (since serve()).
struct FaultStats {
    CameraFault active = CameraFault::kNone;  // the fault in force now
    std::uint64_t windows_started = 0, windows_ended = 0;
    std::uint64_t faulted_frames = 0;         // frames emitted while a fault was in force
};

class SimulatedCameraSource : public FrameSource {
public:
    explicit SimulatedCameraSource(SimulatedCameraConfig cfg);
    ~SimulatedCameraSource() override;
    SimulatedCameraSource(const SimulatedCameraSource&) = delete;
    SimulatedCameraSource& operator=(const SimulatedCameraSource&) = delete;

    // Renders the ring, starts the fake camera (retrying for up to ~3 s while
    // the GVCP port is busy), then the client. Throws std::runtime_error on a
    // bad config or when the fake camera cannot be served.
    void start(Sink sink) override;
    void stop() override;
    // Only the camera: renders the ring and serves the fake GigE camera on
    // interface_address, with no client in this process (for GigE clients in
    // other processes: `seamtrack simcam`). stop() ends it. Throws like start().
    void serve();
    SourceStats stats() const override;

    // The scene loop the ring is rendered from (scene, seed, ring_frames, wobble_mm).
    static vision::SceneLoop scene_loop(const SimulatedCameraConfig& cfg);
    // The spec ring frame `ring_index` is rendered from.
    static vision::SceneSpec ring_spec(const SimulatedCameraConfig& cfg, int ring_index);
    // Lateral position (mm, at Z = 0) of {calibration, groove} in ring frame `ring_index`:
    // calibration_x_mm + wobble * sin(2 pi i / N), and that + line_spacing_mm.
    static std::array<double, 2> truth_lateral_mm(const SimulatedCameraConfig& cfg, int ring_index);

    // Valid after start() (kept after stop() until the next start()).
    int ring_size() const { return static_cast<int>(ring_.size()); }
    const cv::Mat& ring_image(int i) const { return ring_.at(static_cast<std::size_t>(i)).image; }
    const vision::SceneFrame& ring_frame(int i) const { return ring_.at(static_cast<std::size_t>(i)); }
    // Ring frame a delivered frame carries (from its camera_frame_id), -1 if unknown.
    int ring_index(std::uint64_t camera_frame_id) const;

    // The fault in force when the fake camera emitted this frame (kNone if
    // none or unknown); same id rules as ring_index().
    CameraFault fault_of(std::uint64_t camera_frame_id) const;
    FaultStats fault_stats() const;

    const SimulatedCameraConfig& config() const { return cfg_; }

    struct FakeState;  // shared with the fake camera's fill callback

private:
    void start_fault_injection();
    void stop_camera();
    void fault_loop();
    void apply_fault(CameraFault f, bool on);

    SimulatedCameraConfig cfg_;
    std::vector<vision::SceneFrame> ring_;
    std::unique_ptr<FakeState> fake_;
    mutable std::mutex client_mu_;                // guards the client_ pointer (stats() vs start/stop)
    std::shared_ptr<GigECameraSource> client_;
    void* gv_fake_ = nullptr;  // ArvGvFakeCamera*
    std::thread fault_thread_;
    std::mutex fault_mu_;
    std::condition_variable fault_cv_;
    bool fault_stop_ = false;
};

}  // namespace seamtrack::service
