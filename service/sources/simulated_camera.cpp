#include "service/sources/simulated_camera.hpp"

#include <arv.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <numbers>
#include <stdexcept>
#include <thread>
#include <utility>

#include <spdlog/spdlog.h>

#include "service/sources/aravis_runtime.hpp"

namespace seamtrack::service {

struct SimulatedCameraSource::FakeState {
    const std::vector<vision::SceneFrame>* ring = nullptr;
    int width = 0, height = 0;
    std::atomic<std::uint64_t> emitted{0};
    // raw 16-bit frame id -> ring index + 1 (0 = unknown)
    std::array<std::atomic<int>, 65536> ring_of_id{};
};

namespace {

void fill_pattern(ArvBuffer* buffer, void* user_data, guint32 /*exposure_us*/, guint32 /*gain*/,
                  ArvPixelFormat pixel_format) {
    // Runs on the fake camera's thread, under its fill-pattern mutex.
    auto* st = static_cast<SimulatedCameraSource::FakeState*>(user_data);
    const std::uint64_t k = st->emitted.fetch_add(1, std::memory_order_relaxed);
    const auto& ring = *st->ring;
    if (ring.empty()) return;
    const int idx = static_cast<int>(k % ring.size());
    const guint64 id = arv_buffer_get_frame_id(buffer);
    st->ring_of_id[id & 0xFFFF].store(idx + 1, std::memory_order_relaxed);
    if (pixel_format != ARV_PIXEL_FORMAT_MONO_8) return;
    const int w = arv_buffer_get_image_width(buffer);
    const int h = arv_buffer_get_image_height(buffer);
    const cv::Mat& img = ring[static_cast<std::size_t>(idx)].image;
    if (w != img.cols || h != img.rows || !img.isContinuous()) return;
    // The fake camera checked before this call that its buffer holds the
    // payload (w * h for Mono8); arv_buffer_get_data gives its storage.
    auto* dst = static_cast<std::uint8_t*>(const_cast<void*>(arv_buffer_get_data(buffer, nullptr)));
    if (dst == nullptr) return;
    std::memcpy(dst, img.data, static_cast<std::size_t>(w) * static_cast<std::size_t>(h));
}

}  // namespace

SimulatedCameraSource::SimulatedCameraSource(SimulatedCameraConfig cfg) : cfg_(std::move(cfg)) {}

SimulatedCameraSource::~SimulatedCameraSource() { stop(); }

vision::SceneSpec SimulatedCameraSource::ring_spec(const SimulatedCameraConfig& cfg, int ring_index) {
    vision::SceneSpec s = cfg.scene;
    const int n = std::max(1, cfg.ring_frames);
    s.calibration_x_mm += cfg.wobble_mm * std::sin(2.0 * std::numbers::pi * ring_index / n);
    return s;
}

std::array<double, 2> SimulatedCameraSource::truth_lateral_mm(const SimulatedCameraConfig& cfg, int ring_index) {
    const vision::SceneSpec s = ring_spec(cfg, ring_index);
    return {s.calibration_x_mm, s.calibration_x_mm + s.line_spacing_mm};
}

int SimulatedCameraSource::ring_index(std::uint64_t camera_frame_id) const {
    if (!fake_) return -1;
    return fake_->ring_of_id[camera_frame_id & 0xFFFF].load(std::memory_order_relaxed) - 1;
}

void SimulatedCameraSource::serve() {
    if (gv_fake_ != nullptr) throw std::runtime_error("simulated camera: already serving");
    const int W = cfg_.scene.camera.width, H = cfg_.scene.camera.height;
    if (W <= 0 || H <= 0 || W > 8192 || H > 8192)
        throw std::runtime_error("simulated camera: bad scene size " + std::to_string(W) + "x" + std::to_string(H));
    if (const char* why = cfg_.scene.camera.invalid_reason(); why != nullptr && *why != '\0')
        throw std::runtime_error(std::string("simulated camera: bad camera geometry: ") + why);
    if (!(cfg_.frame_rate_hz > 0 && cfg_.frame_rate_hz <= 1000))
        throw std::runtime_error("simulated camera: frame rate must be in (0, 1000]");
    if (cfg_.ring_frames < 1 || cfg_.ring_frames > 10000)
        throw std::runtime_error("simulated camera: ring_frames must be in [1, 10000]");

    // 1. Render the ring (2 threads).
    ring_.assign(static_cast<std::size_t>(cfg_.ring_frames), vision::SceneFrame{});
    {
        auto work = [this](int first) {
            for (int i = first; i < cfg_.ring_frames; i += 2)
                ring_[static_cast<std::size_t>(i)] = vision::SceneGenerator(ring_spec(cfg_, i), cfg_.seed).render(0);
        };
        std::thread t(work, 1);
        work(0);
        t.join();
    }
    for (const auto& f : ring_)
        if (f.image.type() != CV_8UC1 || f.image.cols != W || f.image.rows != H || !f.image.isContinuous())
            throw std::runtime_error("simulated camera: scene generator returned an unexpected image");

    // 2. The fake camera.
    aravis_runtime_acquire();
    fake_ = std::make_unique<FakeState>();
    fake_->ring = &ring_;
    fake_->width = W;
    fake_->height = H;
    ArvGvFakeCamera* gv = nullptr;
    for (int attempt = 0; attempt < 30; ++attempt) {
        gv = arv_gv_fake_camera_new(cfg_.interface_address.c_str(), cfg_.serial.c_str());
        if (gv != nullptr && arv_gv_fake_camera_is_running(gv)) break;
        if (gv != nullptr) g_object_unref(gv);
        gv = nullptr;
        std::this_thread::sleep_for(std::chrono::milliseconds(100));  // GVCP port busy (another camera)
    }
    if (gv == nullptr) {
        fake_.reset();
        aravis_runtime_release();
        throw std::runtime_error("simulated camera: cannot serve a fake GigE camera on " + cfg_.interface_address +
                                 " (GVCP port 3956 in use or no such interface)");
    }
    gv_fake_ = gv;
    ArvFakeCamera* fc = arv_gv_fake_camera_get_fake_camera(gv);
    const auto uW = static_cast<guint32>(W), uH = static_cast<guint32>(H);
    if (uW > ARV_FAKE_CAMERA_SENSOR_WIDTH) arv_fake_camera_write_register(fc, ARV_FAKE_CAMERA_REGISTER_SENSOR_WIDTH, uW);
    if (uH > ARV_FAKE_CAMERA_SENSOR_HEIGHT) arv_fake_camera_write_register(fc, ARV_FAKE_CAMERA_REGISTER_SENSOR_HEIGHT, uH);
    arv_fake_camera_write_register(fc, ARV_FAKE_CAMERA_REGISTER_X_OFFSET, 0);
    arv_fake_camera_write_register(fc, ARV_FAKE_CAMERA_REGISTER_Y_OFFSET, 0);
    arv_fake_camera_write_register(fc, ARV_FAKE_CAMERA_REGISTER_WIDTH, uW);
    arv_fake_camera_write_register(fc, ARV_FAKE_CAMERA_REGISTER_HEIGHT, uH);
    arv_fake_camera_write_register(fc, ARV_FAKE_CAMERA_REGISTER_PIXEL_FORMAT, ARV_PIXEL_FORMAT_MONO_8);
    arv_fake_camera_write_register(fc, ARV_FAKE_CAMERA_REGISTER_ACQUISITION_FRAME_PERIOD_US,
                                   static_cast<guint32>(std::lround(1e6 / cfg_.frame_rate_hz)));
    arv_fake_camera_set_fill_pattern(fc, fill_pattern, fake_.get());
    spdlog::info("simulated camera {} on {}: {}x{} at {} fps, ring of {}", cfg_.serial, cfg_.interface_address, W, H,
                 cfg_.frame_rate_hz, cfg_.ring_frames);
}

void SimulatedCameraSource::stop_camera() {
    if (gv_fake_ != nullptr) {
        auto* gv = static_cast<ArvGvFakeCamera*>(gv_fake_);
        g_object_unref(gv);  // joins the fake camera's thread: no fill callback after this
        gv_fake_ = nullptr;
        aravis_runtime_release();
    }
}

void SimulatedCameraSource::start(Sink sink) {
    {
        std::lock_guard lk(client_mu_);
        if (client_) throw std::runtime_error("simulated camera: already started");
    }
    serve();
    const int W = cfg_.scene.camera.width, H = cfg_.scene.camera.height;

    // 3. The client, through the normal Aravis path.
    GigECameraConfig cc = cfg_.camera;
    cc.address = cfg_.interface_address;
    cc.pixel_format = "Mono8";
    if (cc.roi_width <= 0 || cc.roi_height <= 0) {
        cc.roi_x = 0;
        cc.roi_y = 0;
        cc.roi_width = W;
        cc.roi_height = H;
    }
    if (cc.frame_rate_hz <= 0) cc.frame_rate_hz = cfg_.frame_rate_hz;
    if (cc.packet_size <= 0) cc.packet_size = 8192;  // loopback: 54 packets per 768x576 frame instead of ~300
    auto client = std::make_shared<GigECameraSource>(cc);
    try {
        client->start(std::move(sink));
    } catch (...) {
        stop_camera();
        throw;
    }
    {
        std::lock_guard lk(client_mu_);
        client_ = std::move(client);
    }
}

void SimulatedCameraSource::stop() {
    std::shared_ptr<GigECameraSource> client;
    {
        std::lock_guard lk(client_mu_);
        client = std::move(client_);
        client_.reset();
    }
    if (client) client->stop();
    stop_camera();
    // fake_ (the id -> ring map) stays valid for ring_index() until the next start().
}

SourceStats SimulatedCameraSource::stats() const {
    std::shared_ptr<GigECameraSource> client;
    {
        std::lock_guard lk(client_mu_);
        client = client_;
    }
    if (!client) {
        SourceStats s;
        s.description = "Simulated GigE camera " + cfg_.serial + " (stopped)";
        return s;
    }
    SourceStats s = client->stats();
    s.description = "Simulated " + s.description;
    return s;
}

}  // namespace seamtrack::service
