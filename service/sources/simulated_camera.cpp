#include "service/sources/simulated_camera.hpp"

#include <arv.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <thread>
#include <utility>

#include <spdlog/spdlog.h>

#include "clock/steady_clock.hpp"
#include "service/sources/aravis_runtime.hpp"

namespace seamtrack::service {

struct SimulatedCameraSource::FakeState {
    const std::vector<vision::SceneFrame>* ring = nullptr;
    int width = 0, height = 0;
    std::atomic<std::uint64_t> emitted{0};
    // raw 16-bit frame id -> ring index + 1 (0 = unknown)
    std::array<std::atomic<int>, 65536> ring_of_id{};
    // Fault injection: the fault in force (CameraFault), and per raw id the one
    // in force when that frame was emitted.
    std::atomic<std::uint8_t> fault{0};
    std::array<std::atomic<std::uint8_t>, 65536> fault_of_id{};
    std::atomic<std::uint64_t> faulted_frames{0}, windows_started{0}, windows_ended{0};
    std::uint64_t noise_state = 0x9E3779B97F4A7C15ull;  // fill thread only
};

const char* to_string(CameraFault f) {
    switch (f) {
        case CameraFault::kNone: return "none";
        case CameraFault::kWrongSize: return "wrong-size";
        case CameraFault::kWrongFormat: return "wrong-format";
        case CameraFault::kIncomplete: return "incomplete";
        case CameraFault::kNoise: return "noise";
        case CameraFault::kBlack: return "black";
        case CameraFault::kSaturated: return "saturated";
        case CameraFault::kTruncated: return "truncated";
    }
    return "unknown";
}

std::optional<std::vector<CameraFault>> parse_camera_faults(std::string_view text) {
    using F = CameraFault;
    std::vector<F> out;
    std::size_t pos = 0;
    while (pos <= text.size()) {
        const std::size_t comma = text.find(',', pos);
        const std::string_view item = text.substr(pos, comma == std::string_view::npos ? comma : comma - pos);
        if (item == "corrupt") {
            out.insert(out.end(), {F::kNoise, F::kBlack, F::kSaturated, F::kTruncated});
        } else if (item == "mixed") {
            out.insert(out.end(), {F::kWrongSize, F::kWrongFormat, F::kIncomplete, F::kNoise, F::kBlack,
                                   F::kSaturated, F::kTruncated});
        } else {
            bool found = false;
            for (F f : {F::kWrongSize, F::kWrongFormat, F::kIncomplete, F::kNoise, F::kBlack, F::kSaturated,
                        F::kTruncated})
                if (item == to_string(f)) {
                    out.push_back(f);
                    found = true;
                }
            if (!found) return std::nullopt;
        }
        if (comma == std::string_view::npos) break;
        pos = comma + 1;
    }
    if (out.empty()) return std::nullopt;
    return out;
}

std::string FaultInjection::invalid_reason(int scene_width, int scene_height) const {
    if (!enabled()) return "";
    if (start.count() < 0) return "fault start must be >= 0 ms";
    if (duration.count() <= 0) return "fault duration must be > 0 ms";
    if (period < duration) return "fault period must be >= the fault duration";
    if (windows < 0) return "fault windows must be >= 0";
    for (CameraFault f : kinds) {
        if (f == CameraFault::kNone) return "fault kind 'none' in the schedule";
        if (f == CameraFault::kIncomplete && !(loss_ratio > 0 && loss_ratio <= 1))
            return "fault loss ratio must be in (0, 1]";
        if (f == CameraFault::kWrongSize &&
            (wrong_width < 1 || wrong_height < 1 || wrong_width > scene_width || wrong_height > scene_height ||
             (wrong_width == scene_width && wrong_height == scene_height)))
            return "wrong-size ROI " + std::to_string(wrong_width) + "x" + std::to_string(wrong_height) +
                   " must differ from and fit in the scene " + std::to_string(scene_width) + "x" +
                   std::to_string(scene_height);
        if (f == CameraFault::kWrongFormat &&
            (((wrong_pixel_format >> 16) & 0xFF) != 8 || wrong_pixel_format == ARV_PIXEL_FORMAT_MONO_8))
            return "wrong-format pixel format must be an 8-bit format other than Mono8";
    }
    return "";
}

namespace {

std::uint8_t next_noise_byte(std::uint64_t& x) {
    x ^= x << 13;  // xorshift64
    x ^= x >> 7;
    x ^= x << 17;
    return static_cast<std::uint8_t>(x >> 56);
}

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
    const auto fault = static_cast<CameraFault>(st->fault.load(std::memory_order_acquire));
    st->fault_of_id[id & 0xFFFF].store(static_cast<std::uint8_t>(fault), std::memory_order_relaxed);
    if (fault != CameraFault::kNone) st->faulted_frames.fetch_add(1, std::memory_order_relaxed);
    // 8-bit formats only: Mono8, or the one a wrong-format fault switched to
    // (the pixels of a raw Bayer frame of a grey scene look the same).
    if (((static_cast<std::uint32_t>(pixel_format) >> 16) & 0xFF) != 8) return;
    const int w = arv_buffer_get_image_width(buffer);
    const int h = arv_buffer_get_image_height(buffer);
    const cv::Mat& img = ring[static_cast<std::size_t>(idx)].image;
    if (w <= 0 || h <= 0 || w > img.cols || h > img.rows || !img.isContinuous()) return;
    // The fake camera checked before this call that its buffer holds the
    // payload (w * h at 8 bit); arv_buffer_get_data gives its storage (its
    // size argument is the received size, not the capacity: not usable here).
    auto* dst = static_cast<std::uint8_t*>(const_cast<void*>(arv_buffer_get_data(buffer, nullptr)));
    const std::size_t n = static_cast<std::size_t>(w) * static_cast<std::size_t>(h);
    if (dst == nullptr) return;
    if (w != img.cols || h != img.rows) {  // a smaller ROI: the top-left crop of the scene
        for (int y = 0; y < h; ++y)
            std::memcpy(dst + static_cast<std::size_t>(y) * static_cast<std::size_t>(w), img.ptr(y),
                        static_cast<std::size_t>(w));
        return;
    }
    switch (fault) {
        case CameraFault::kNoise:
            for (std::size_t i = 0; i < n; ++i) dst[i] = next_noise_byte(st->noise_state);
            break;
        case CameraFault::kBlack: std::memset(dst, 0, n); break;
        case CameraFault::kSaturated: std::memset(dst, 255, n); break;
        case CameraFault::kTruncated: {
            const std::size_t top = static_cast<std::size_t>(w) * static_cast<std::size_t>(h / 2);
            std::memcpy(dst, img.data, top);
            std::memset(dst + top, 0, n - top);
            break;
        }
        default: std::memcpy(dst, img.data, n); break;
    }
}

void check_config(const SimulatedCameraConfig& cfg) {
    const int W = cfg.scene.camera.width, H = cfg.scene.camera.height;
    if (W <= 0 || H <= 0 || W > 8192 || H > 8192)
        throw std::runtime_error("simulated camera: bad scene size " + std::to_string(W) + "x" + std::to_string(H));
    if (const char* why = cfg.scene.camera.invalid_reason(); why != nullptr && *why != '\0')
        throw std::runtime_error(std::string("simulated camera: bad camera geometry: ") + why);
    if (!(cfg.frame_rate_hz > 0 && cfg.frame_rate_hz <= 1000))
        throw std::runtime_error("simulated camera: frame rate must be in (0, 1000]");
    if (cfg.images.empty() && (cfg.ring_frames < 1 || cfg.ring_frames > 10000))
        throw std::runtime_error("simulated camera: ring_frames must be in [1, 10000]");
    if (cfg.images.size() > 10000) throw std::runtime_error("simulated camera: at most 10000 images");
    for (std::size_t i = 0; i < cfg.images.size(); ++i) {
        const cv::Mat& m = cfg.images[i];
        if (m.type() != CV_8UC1 || m.cols != W || m.rows != H)
            throw std::runtime_error("simulated camera: image " + std::to_string(i + 1) + " is " +
                                     std::to_string(m.cols) + "x" + std::to_string(m.rows) +
                                     (m.type() == CV_8UC1 ? "" : " (not 8-bit grey)") + ", the scene is " +
                                     std::to_string(W) + "x" + std::to_string(H) + " 8-bit grey");
    }
    if (const std::string why = cfg.faults.invalid_reason(W, H); !why.empty())
        throw std::runtime_error("simulated camera: " + why);
}

// Renders the ring on 2 threads into `ring`; every frame must be W x H mono 8, continuous.
void render_ring(const SimulatedCameraConfig& cfg, std::vector<vision::SceneFrame>& ring) {
    if (!cfg.images.empty()) {  // given frames (checked by check_config), each its own continuous copy
        ring.assign(cfg.images.size(), vision::SceneFrame{});
        for (std::size_t i = 0; i < ring.size(); ++i) ring[i].image = cfg.images[i].clone();
        return;
    }
    ring.assign(static_cast<std::size_t>(cfg.ring_frames), vision::SceneFrame{});
    {
        const vision::SceneLoop loop = SimulatedCameraSource::scene_loop(cfg);
        auto work = [&cfg, &ring, &loop](int first) {
            for (int i = first; i < cfg.ring_frames; i += 2) ring[static_cast<std::size_t>(i)] = loop.render(i);
        };
        std::thread t(work, 1);
        work(0);
        t.join();
    }
    const int W = cfg.scene.camera.width, H = cfg.scene.camera.height;
    for (const auto& f : ring)
        if (f.image.type() != CV_8UC1 || f.image.cols != W || f.image.rows != H || !f.image.isContinuous())
            throw std::runtime_error("simulated camera: scene generator returned an unexpected image");
}

// The fake GigE camera on cfg.interface_address, retrying for ~3 s while the
// GVCP port is busy (another camera); nullptr when it never runs.
ArvGvFakeCamera* open_fake_camera(const SimulatedCameraConfig& cfg) {
    ArvGvFakeCamera* gv = nullptr;
    for (int attempt = 0; attempt < 30; ++attempt) {
        gv = arv_gv_fake_camera_new(cfg.interface_address.c_str(), cfg.serial.c_str());
        if (gv != nullptr && arv_gv_fake_camera_is_running(gv)) break;
        if (gv != nullptr) g_object_unref(gv);
        gv = nullptr;
        std::this_thread::sleep_for(std::chrono::milliseconds(100));  // GVCP port busy (another camera)
    }
    return gv;
}

// Frame size (the sensor enlarged to it if needed), mono 8 and the frame period.
void set_frame_registers(ArvFakeCamera* fc, int W, int H, double frame_rate_hz) {
    const auto uW = static_cast<guint32>(W), uH = static_cast<guint32>(H);
    if (uW > ARV_FAKE_CAMERA_SENSOR_WIDTH)
        arv_fake_camera_write_register(fc, ARV_FAKE_CAMERA_REGISTER_SENSOR_WIDTH, uW);
    if (uH > ARV_FAKE_CAMERA_SENSOR_HEIGHT)
        arv_fake_camera_write_register(fc, ARV_FAKE_CAMERA_REGISTER_SENSOR_HEIGHT, uH);
    arv_fake_camera_write_register(fc, ARV_FAKE_CAMERA_REGISTER_X_OFFSET, 0);
    arv_fake_camera_write_register(fc, ARV_FAKE_CAMERA_REGISTER_Y_OFFSET, 0);
    arv_fake_camera_write_register(fc, ARV_FAKE_CAMERA_REGISTER_WIDTH, uW);
    arv_fake_camera_write_register(fc, ARV_FAKE_CAMERA_REGISTER_HEIGHT, uH);
    arv_fake_camera_write_register(fc, ARV_FAKE_CAMERA_REGISTER_PIXEL_FORMAT, ARV_PIXEL_FORMAT_MONO_8);
    arv_fake_camera_write_register(fc, ARV_FAKE_CAMERA_REGISTER_ACQUISITION_FRAME_PERIOD_US,
                                   static_cast<guint32>(std::lround(1e6 / frame_rate_hz)));
}

}  // namespace

SimulatedCameraSource::SimulatedCameraSource(SimulatedCameraConfig cfg) : cfg_(std::move(cfg)) {}

SimulatedCameraSource::~SimulatedCameraSource() { stop(); }

vision::SceneLoop SimulatedCameraSource::scene_loop(const SimulatedCameraConfig& cfg) {
    return {cfg.scene, cfg.seed, cfg.ring_frames, cfg.wobble_mm};
}

vision::SceneSpec SimulatedCameraSource::ring_spec(const SimulatedCameraConfig& cfg, int ring_index) {
    return scene_loop(cfg).frame_spec(ring_index);
}

std::array<double, 2> SimulatedCameraSource::truth_lateral_mm(const SimulatedCameraConfig& cfg, int ring_index) {
    return scene_loop(cfg).truth_lateral_mm(ring_index);
}

int SimulatedCameraSource::ring_index(std::uint64_t camera_frame_id) const {
    if (!fake_) return -1;
    return fake_->ring_of_id[camera_frame_id & 0xFFFF].load(std::memory_order_relaxed) - 1;
}

CameraFault SimulatedCameraSource::fault_of(std::uint64_t camera_frame_id) const {
    if (!fake_) return CameraFault::kNone;
    return static_cast<CameraFault>(fake_->fault_of_id[camera_frame_id & 0xFFFF].load(std::memory_order_relaxed));
}

FaultStats SimulatedCameraSource::fault_stats() const {
    FaultStats s;
    if (!fake_) return s;
    s.active = static_cast<CameraFault>(fake_->fault.load(std::memory_order_acquire));
    s.windows_started = fake_->windows_started.load();
    s.windows_ended = fake_->windows_ended.load();
    s.faulted_frames = fake_->faulted_frames.load();
    return s;
}

// Injector thread (serve() .. stop_camera()): register writes go straight into
// the fake camera's register memory, as the camera's own firmware would change
// them; the loss ratio is the GV fake camera's GVSP sender setting.
void SimulatedCameraSource::apply_fault(CameraFault f, bool on) {
    auto* gv = static_cast<ArvGvFakeCamera*>(gv_fake_);
    ArvFakeCamera* fc = arv_gv_fake_camera_get_fake_camera(gv);
    const FaultInjection& fi = cfg_.faults;
    if (on) fake_->fault.store(static_cast<std::uint8_t>(f), std::memory_order_release);
    switch (f) {
        case CameraFault::kWrongSize:
            arv_fake_camera_write_register(fc, ARV_FAKE_CAMERA_REGISTER_WIDTH,
                                           static_cast<guint32>(on ? fi.wrong_width : fake_->width));
            arv_fake_camera_write_register(fc, ARV_FAKE_CAMERA_REGISTER_HEIGHT,
                                           static_cast<guint32>(on ? fi.wrong_height : fake_->height));
            break;
        case CameraFault::kWrongFormat:
            arv_fake_camera_write_register(fc, ARV_FAKE_CAMERA_REGISTER_PIXEL_FORMAT,
                                           on ? fi.wrong_pixel_format : ARV_PIXEL_FORMAT_MONO_8);
            break;
        case CameraFault::kIncomplete:
            g_object_set(gv, "gvsp-lost-ratio", on ? fi.loss_ratio : 0.0, nullptr);
            break;
        default: break;  // content faults: the fill callback reads fake_->fault
    }
    if (!on) fake_->fault.store(static_cast<std::uint8_t>(CameraFault::kNone), std::memory_order_release);
}

void SimulatedCameraSource::fault_loop() {
    const FaultInjection& fi = cfg_.faults;
    const SteadyTime t0 = SteadyClock().now();  // real time: the windows are condition-variable waits
    std::unique_lock lk(fault_mu_);
    auto wait_until = [&](SteadyTime t) {
        return !fault_cv_.wait_until(lk, t, [this] { return fault_stop_; });  // false: stop requested
    };
    for (std::uint64_t n = 0; fi.windows == 0 || n < static_cast<std::uint64_t>(fi.windows); ++n) {
        const auto begin = t0 + fi.start + fi.period * static_cast<std::int64_t>(n);
        if (!wait_until(begin)) return;
        const CameraFault f = fi.kinds[n % fi.kinds.size()];
        apply_fault(f, true);
        fake_->windows_started.fetch_add(1);
        spdlog::info("simulated camera: fault window {} ({}) begins, {} ms", n + 1, to_string(f),
                     fi.duration.count());
        const bool go_on = wait_until(begin + fi.duration);
        apply_fault(f, false);
        fake_->windows_ended.fetch_add(1);
        spdlog::info("simulated camera: fault window {} ({}) ends", n + 1, to_string(f));
        if (!go_on) return;
    }
    spdlog::info("simulated camera: fault schedule done ({} windows)", fi.windows);
}

void SimulatedCameraSource::serve() {
    if (gv_fake_ != nullptr) throw std::runtime_error("simulated camera: already serving");
    check_config(cfg_);
    const int W = cfg_.scene.camera.width, H = cfg_.scene.camera.height;
    render_ring(cfg_, ring_);

    aravis_runtime_acquire();
    fake_ = std::make_unique<FakeState>();
    fake_->ring = &ring_;
    fake_->width = W;
    fake_->height = H;
    ArvGvFakeCamera* gv = open_fake_camera(cfg_);
    if (gv == nullptr) {
        fake_.reset();
        aravis_runtime_release();
        throw std::runtime_error("simulated camera: cannot serve a fake GigE camera on " + cfg_.interface_address +
                                 " (GVCP port 3956 in use or no such interface)");
    }
    gv_fake_ = gv;
    ArvFakeCamera* fc = arv_gv_fake_camera_get_fake_camera(gv);
    set_frame_registers(fc, W, H, cfg_.frame_rate_hz);
    arv_fake_camera_set_fill_pattern(fc, fill_pattern, fake_.get());
    spdlog::info("simulated camera {} on {}: {}x{} at {} fps, ring of {}{}", cfg_.serial, cfg_.interface_address, W, H,
                 cfg_.frame_rate_hz, ring_.size(), cfg_.images.empty() ? "" : " given images");
    if (cfg_.faults.enabled()) start_fault_injection();
}

// The injector thread, after checking that this Aravis can drop packets if a window needs it.
void SimulatedCameraSource::start_fault_injection() {
    const bool needs_loss = std::find(cfg_.faults.kinds.begin(), cfg_.faults.kinds.end(), CameraFault::kIncomplete) !=
                            cfg_.faults.kinds.end();
    auto* gv = static_cast<ArvGvFakeCamera*>(gv_fake_);
    if (needs_loss && g_object_class_find_property(G_OBJECT_GET_CLASS(gv), "gvsp-lost-ratio") == nullptr) {
        stop_camera();
        throw std::runtime_error(
            "simulated camera: this Aravis has no ArvGvFakeCamera gvsp-lost-ratio: cannot drop packets");
    }
    std::string kinds;
    for (CameraFault f : cfg_.faults.kinds) {
        if (!kinds.empty()) kinds += ',';
        kinds += to_string(f);
    }
    spdlog::info("simulated camera: fault injection {} for {} ms every {} ms from {} ms, {} windows", kinds,
                 cfg_.faults.duration.count(), cfg_.faults.period.count(), cfg_.faults.start.count(),
                 cfg_.faults.windows == 0 ? std::string("unlimited") : std::to_string(cfg_.faults.windows));
    fault_stop_ = false;
    fault_thread_ = std::thread([this] { fault_loop(); });
}

void SimulatedCameraSource::stop_camera() {
    if (fault_thread_.joinable()) {
        {
            std::lock_guard lk(fault_mu_);
            fault_stop_ = true;
        }
        fault_cv_.notify_all();
        fault_thread_.join();  // restores the registers of a window in progress
    }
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
