#include "service/sources/gige_camera_source.hpp"

#include <arv.h>

#include <sys/mman.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <utility>

#include <spdlog/spdlog.h>

#include "clock/steady_clock.hpp"
#include "service/sources/aravis_runtime.hpp"
#include "service/sources/gvcp_probe.hpp"

namespace seamtrack::service {

// ---------------------------------------------------------------- pure helpers
namespace gige_detail {

FrameIdUnwrapper::Result FrameIdUnwrapper::next(std::uint64_t raw) {
    Result r;
    if (raw == 0) zero_seen_ = true;
    const bool extended = raw > 0xFFFF || (have_last_ && last_raw_ > 0xFFFF);
    if (!have_last_ || rebase_) {
        epoch_base_ = have_last_ ? (last_ / 65536 + 1) * 65536 : 0;
        r.id = epoch_base_ + raw;
        have_last_ = true;
        rebase_ = false;
        backward_count_ = 0;
        last_raw_ = raw;
        last_ = r.id;
        return r;
    }
    if (extended) {
        if (raw <= last_raw_) {
            if (++backward_count_ >= 3) {  // the camera restarted its count
                rebase_ = true;
                return next(raw);
            }
            r.id = last_;
            r.duplicate = true;
            return r;
        }
        r.missing = raw - last_raw_ - 1;
    } else {
        const std::uint64_t d = (raw - last_raw_) & 0xFFFF;
        if (d == 0 || d >= 0x8000) {  // same id or older than the previous one
            if (++backward_count_ >= 3) {
                rebase_ = true;
                return next(raw);
            }
            r.id = last_;
            r.duplicate = true;
            return r;
        }
        const bool wrapped = raw < last_raw_;
        if (wrapped) epoch_base_ += 65536;
        r.missing = d - 1;
        // Id 0 lies between the two and the camera never sends 0: not a loss.
        if (wrapped && raw != 0 && !zero_seen_ && r.missing > 0) r.missing -= 1;
    }
    backward_count_ = 0;
    r.id = epoch_base_ + raw;
    last_raw_ = raw;
    last_ = r.id;
    return r;
}

void FrameIdUnwrapper::new_session() {
    if (have_last_) rebase_ = true;
    zero_seen_ = false;
    backward_count_ = 0;
}

std::chrono::milliseconds backoff_delay(std::uint64_t failures, std::chrono::milliseconds initial,
                                        std::chrono::milliseconds max_delay) {
    const std::int64_t lo = std::max<std::int64_t>(1, initial.count());
    const std::int64_t hi = std::max<std::int64_t>(lo, max_delay.count());
    std::int64_t d = lo;
    for (std::uint64_t i = 0; i < failures && d < hi; ++i) d *= 2;
    return std::chrono::milliseconds(std::min(d, hi));
}

SteadyTime realtime_ns_to_steady(std::uint64_t system_ns, SteadyTime steady_now, std::int64_t realtime_now_ns) {
    if (system_ns == 0) return steady_now;
    const std::int64_t age_ns = realtime_now_ns - static_cast<std::int64_t>(system_ns);
    if (age_ns < 0) return steady_now;                   // in the future: clamp
    if (age_ns > 10'000'000'000LL) return steady_now;    // implausible (clock jump)
    return steady_now - std::chrono::duration_cast<SteadyTime::duration>(std::chrono::nanoseconds(age_ns));
}

}  // namespace gige_detail

// ---------------------------------------------------------------- session
struct GigECameraSource::Session {
    ArvCamera* camera = nullptr;
    ArvStream* stream = nullptr;
    ArvDevice* device = nullptr;  // borrowed from camera
    bool gv = false;              // a GigE Vision camera (packet size, stream options)
    gulong control_lost_handler = 0;
    bool acquiring = false;
    int width = 0, height = 0;
    ArvPixelFormat format = 0;
    int bytes_per_pixel = 1;
    int shift = 0;
    std::string description;
    SteadyTime started{};
    bool got_frame = false;
    std::chrono::milliseconds frame_timeout{500};  // max(config, 3 frame periods)
};

namespace {

void on_control_lost(ArvGvDevice*, gpointer user_data) {
    // Heartbeat thread: only set the flag, the grab thread tears down.
    static_cast<std::atomic<bool>*>(user_data)->store(true, std::memory_order_release);
}

std::string take_error(GError*& e) {
    std::string m = e != nullptr && e->message != nullptr ? e->message : "unknown error";
    if (e != nullptr) g_clear_error(&e);
    return m;
}

constexpr auto kPopTimeout = std::chrono::milliseconds(50);

// A stream buffer in pages of its own, unmapped when Aravis destroys the buffer
// (with its stream, at the end of a session). From malloc, every reconnect's
// buffers (8 x 442 KB at 768x576) were freed into heaps fragmented by the next
// session's, and the resident size drifted by megabytes over a day of reconnects.
struct MappedBuffer {
    void* data;
    std::size_t size;
};

void unmap_stream_buffer(gpointer p) {
    auto* m = static_cast<MappedBuffer*>(p);
    ::munmap(m->data, m->size);
    delete m;
}

ArvBuffer* new_stream_buffer(std::size_t size) {
    void* data = ::mmap(nullptr, size, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (data == MAP_FAILED) return arv_buffer_new(size, nullptr);  // out of address space: let Aravis try
    return arv_buffer_new_full(size, data, new MappedBuffer{data, size}, unmap_stream_buffer);
}

const char* buffer_status_name(ArvBufferStatus st) {
    switch (st) {
        case ARV_BUFFER_STATUS_SUCCESS: return "success";
        case ARV_BUFFER_STATUS_CLEARED: return "cleared";
        case ARV_BUFFER_STATUS_TIMEOUT: return "timeout before all packets arrived";
        case ARV_BUFFER_STATUS_MISSING_PACKETS: return "missing packets";
        case ARV_BUFFER_STATUS_WRONG_PACKET_ID: return "wrong packet id";
        case ARV_BUFFER_STATUS_SIZE_MISMATCH: return "payload larger than the buffer";
        case ARV_BUFFER_STATUS_FILLING: return "still filling";
        case ARV_BUFFER_STATUS_ABORTED: return "aborted";
        default: return "unknown status";
    }
}

// Aravis' stream thread fills a buffer and hands it over through a GAsyncQueue
// (uninstrumented GLib futex locking): TSan cannot see that hand-over, so it
// would flag -- and, slowly, check against suppressions -- every byte we copy
// out. The copy is ordered by the queue; tell TSan to ignore just these reads.
#if defined(__SANITIZE_THREAD__)
#define SEAMTRACK_TSAN 1
#elif defined(__has_feature)
#if __has_feature(thread_sanitizer)
#define SEAMTRACK_TSAN 1
#endif
#endif
#ifdef SEAMTRACK_TSAN
extern "C" void __tsan_ignore_thread_begin();
extern "C" void __tsan_ignore_thread_end();
struct TsanIgnoreScope {
    TsanIgnoreScope() { __tsan_ignore_thread_begin(); }
    ~TsanIgnoreScope() { __tsan_ignore_thread_end(); }
    TsanIgnoreScope(const TsanIgnoreScope&) = delete;
    TsanIgnoreScope& operator=(const TsanIgnoreScope&) = delete;
};
#else
struct TsanIgnoreScope {};
#endif

}  // namespace

GigECameraSource::GigECameraSource(GigECameraConfig cfg) : ThreadedSource(steady_clock()), cfg_(std::move(cfg)) {}

GigECameraSource::~GigECameraSource() { stop(); }

void GigECameraSource::start(Sink sink) {
    if (thread_running()) throw std::runtime_error("GigE source " + cfg_.address + ": already started");
    if (cfg_.address.empty()) throw std::runtime_error("GigE source: empty camera address");
    const std::string& pf = cfg_.pixel_format;
    if (pf != "Mono8" && pf != "Mono10" && pf != "Mono12" && pf != "Mono16")
        throw std::runtime_error("GigE source " + cfg_.address + ": unsupported pixel format '" + pf +
                                 "' (Mono8, Mono10, Mono12, Mono16)");
    if (cfg_.buffers < 1) throw std::runtime_error("GigE source " + cfg_.address + ": buffers must be >= 1");
    if (cfg_.roi_x < 0 || cfg_.roi_y < 0 || cfg_.roi_width < 0 || cfg_.roi_height < 0)
        throw std::runtime_error("GigE source " + cfg_.address + ": negative ROI");
    if (cfg_.frame_timeout.count() <= 0) throw std::runtime_error("GigE source " + cfg_.address + ": frame_timeout must be > 0");
    aravis_runtime_acquire();
    {
        std::lock_guard lk(mu_);
        arv_completed_base_ = arv_failures_base_ = arv_underruns_base_ = 0;
        arv_failures_now_ = 0;
    }
    unwrapper_ = gige_detail::FrameIdUnwrapper{};
    sequence_ = 0;
    ever_streamed_ = false;
    SourceStats initial;
    initial.state = SourceState::kConnecting;
    initial.description = "GigE " + cfg_.address;
    start_thread(std::move(sink), std::move(initial));
}

void GigECameraSource::on_stopped() { aravis_runtime_release(); }

void GigECameraSource::complete_stats(SourceStats& s) const {
    s.connected = s.state == SourceState::kStreaming;
    // Aravis' own failure count (same events as our popped failed buffers).
    s.stream_errors = std::max(s.stream_errors, arv_failures_base_ + arv_failures_now_);
}

void GigECameraSource::set_state(SourceState st) {
    std::lock_guard lk(mu_);
    stats_.state = st;
    stats_.connected = st == SourceState::kStreaming;
}

void GigECameraSource::note_error(const std::string& msg) {
    spdlog::warn("GigE {}: {}", cfg_.address, msg);
    std::lock_guard lk(mu_);
    stats_.last_error = msg;
}

void GigECameraSource::run() {
    std::uint64_t failures = 0;  // consecutive failed attempts
    while (!stop_requested()) {
        set_state(SourceState::kConnecting);
        Session s;
        std::string err;
        if (!open_session(s, err)) {
            close_session(s);
            if (stop_requested()) break;
            {
                std::lock_guard lk(mu_);
                ++stats_.connect_failures;
            }
            note_error(err);
            if (!wait_for(gige_detail::backoff_delay(failures++, cfg_.reconnect_initial, cfg_.reconnect_max))) break;
            continue;
        }
        failures = 0;
        {
            std::lock_guard lk(mu_);
            if (ever_streamed_) ++stats_.reconnects;
            stats_.description = s.description;
            stats_.state = SourceState::kStreaming;
            stats_.connected = true;
            restart_rate(now());
        }
        ever_streamed_ = true;
        spdlog::info("GigE {}: streaming, {}", cfg_.address, s.description);
        stream_session(s);
        if (!stop_requested()) set_state(SourceState::kDisconnected);
        close_session(s);
        if (stop_requested()) break;
        // Back off once before the first re-open: a camera that just dropped us
        // (or restarted) needs a moment; a controller heartbeat may still hold it.
        if (!wait_for(gige_detail::backoff_delay(0, cfg_.reconnect_initial, cfg_.reconnect_max))) break;
    }
}

// Connect, configure, read back, stream, start: each step either succeeds or
// says why in `err` (what a failed attempt reports); settings a camera may
// refuse (exposure, gain, ...) are only warnings.
bool GigECameraSource::open_session(Session& s, std::string& err) {
    if (!connect(s, err) || !set_format_and_region(s, err)) return false;
    apply_optional_settings(s);
    const guint packet = negotiate_packet_size(s);
    std::size_t buffer_size = 0;
    std::string format_name;
    if (!read_back_format(s, format_name, buffer_size, err) || !create_stream(s, buffer_size, err) ||
        !start_acquisition(s, err))
        return false;
    s.description = describe(s, format_name, packet);
    return true;
}

// Probe, open the camera by address, and watch for control-lost.
bool GigECameraSource::connect(Session& s, std::string& err) {
    GError* e = nullptr;
    control_lost_.store(false);
    const std::string& addr = cfg_.address;
    switch (probe_gvcp(addr, std::chrono::milliseconds(300), stop_flag())) {
        case GvcpProbe::kNoAnswer: err = "cannot open camera " + addr + ": no answer to GVCP discovery"; return false;
        case GvcpProbe::kStopped: err = "stopped"; return false;
        case GvcpProbe::kAnswered:
        case GvcpProbe::kNotAnIp: break;
    }
    s.camera = arv_camera_new(addr.c_str(), &e);
    if (s.camera == nullptr) {
        err = "cannot open camera " + addr + ": " + take_error(e);
        return false;
    }
    if (stop_requested()) {
        err = "stopped";
        return false;
    }
    s.gv = arv_camera_is_gv_device(s.camera);
    if (s.gv) {
        s.device = arv_camera_get_device(s.camera);
        s.control_lost_handler =
            g_signal_connect(s.device, "control-lost", G_CALLBACK(on_control_lost), &control_lost_);
    }
    return true;
}

bool GigECameraSource::set_format_and_region(Session& s, std::string& err) const {
    GError* e = nullptr;
    const std::string& addr = cfg_.address;
    // A previous controller (our own lost session, or a crashed client) may
    // have left the camera acquiring, streaming to a dead port, with its
    // transport parameters locked: stop first (best effort).
    arv_camera_stop_acquisition(s.camera, &e);
    if (e != nullptr) g_clear_error(&e);

    arv_camera_set_pixel_format_from_string(s.camera, cfg_.pixel_format.c_str(), &e);
    if (e != nullptr) {
        err = "camera " + addr + ": cannot set pixel format " + cfg_.pixel_format + ": " + take_error(e);
        return false;
    }
    // Region: width/height 0 = the maximum at the offset.
    gint wmin = 0, wmax = 0, hmin = 0, hmax = 0;
    arv_camera_get_width_bounds(s.camera, &wmin, &wmax, &e);
    if (e == nullptr) arv_camera_get_height_bounds(s.camera, &hmin, &hmax, &e);
    if (e != nullptr) {
        err = "camera " + addr + ": cannot read the size bounds: " + take_error(e);
        return false;
    }
    const int w = cfg_.roi_width > 0 ? cfg_.roi_width : wmax - cfg_.roi_x;
    const int h = cfg_.roi_height > 0 ? cfg_.roi_height : hmax - cfg_.roi_y;
    if (w <= 0 || h <= 0 || cfg_.roi_x + w > wmax || cfg_.roi_y + h > hmax) {
        err = "camera " + addr + ": ROI " + std::to_string(cfg_.roi_x) + "," + std::to_string(cfg_.roi_y) + " " +
              std::to_string(w) + "x" + std::to_string(h) + " outside the sensor " + std::to_string(wmax) + "x" +
              std::to_string(hmax);
        return false;
    }
    arv_camera_set_region(s.camera, cfg_.roi_x, cfg_.roi_y, w, h, &e);
    if (e != nullptr) {
        err = "camera " + addr + ": cannot set ROI: " + take_error(e);
        return false;
    }
    return true;
}

// Continuous acquisition, exposure, gain, frame rate: a refusal is logged, not fatal.
void GigECameraSource::apply_optional_settings(Session& s) {
    GError* e = nullptr;
    arv_camera_set_acquisition_mode(s.camera, ARV_ACQUISITION_MODE_CONTINUOUS, &e);
    if (e != nullptr) note_error("cannot set continuous acquisition: " + take_error(e));
    if (cfg_.exposure_us >= 0) {
        arv_camera_set_exposure_time(s.camera, cfg_.exposure_us, &e);
        if (e != nullptr) note_error("cannot set exposure: " + take_error(e));
    }
    if (cfg_.gain >= 0) {
        arv_camera_set_gain(s.camera, cfg_.gain, &e);
        if (e != nullptr) note_error("cannot set gain: " + take_error(e));
    }
    if (cfg_.frame_rate_hz > 0) {
        if (arv_camera_is_feature_available(s.camera, "AcquisitionFrameRateEnable", nullptr)) {
            arv_camera_set_boolean(s.camera, "AcquisitionFrameRateEnable", TRUE, &e);
            if (e != nullptr) note_error("cannot enable AcquisitionFrameRateEnable: " + take_error(e));
        }
        arv_camera_set_frame_rate(s.camera, cfg_.frame_rate_hz, &e);
        if (e != nullptr) note_error("cannot set frame rate: " + take_error(e));
    }
}

// GigE only: the configured packet size, else (or when refused) negotiated.
// Returns the packet size in force, 0 when not a GigE camera or unknown.
guint GigECameraSource::negotiate_packet_size(Session& s) {
    if (!s.gv) return 0;
    GError* e = nullptr;
    guint packet = 0;
    if (cfg_.packet_size > 0) {
        arv_camera_gv_set_packet_size(s.camera, cfg_.packet_size, &e);
        if (e != nullptr) {
            note_error("packet size " + std::to_string(cfg_.packet_size) + " refused (" + take_error(e) +
                       "), negotiating");
            packet = arv_camera_gv_auto_packet_size(s.camera, &e);
        }
    } else {
        packet = arv_camera_gv_auto_packet_size(s.camera, &e);
    }
    if (e != nullptr) {
        note_error("packet size negotiation failed: " + take_error(e));
    }
    packet = arv_camera_gv_get_packet_size(s.camera, &e);
    if (e != nullptr) g_clear_error(&e);
    return packet;
}

// What the camera will send: size, pixel layout, and the buffer size that holds it.
bool GigECameraSource::read_back_format(Session& s, std::string& format_name, std::size_t& buffer_size,
                                        std::string& err) const {
    GError* e = nullptr;
    const std::string& addr = cfg_.address;
    gint x = 0, y = 0;
    arv_camera_get_region(s.camera, &x, &y, &s.width, &s.height, &e);
    if (e == nullptr) s.format = arv_camera_get_pixel_format(s.camera, &e);
    if (e != nullptr) {
        err = "camera " + addr + ": cannot read back the format: " + take_error(e);
        return false;
    }
    switch (s.format) {
        case ARV_PIXEL_FORMAT_MONO_8: s.bytes_per_pixel = 1; s.shift = 0; format_name = "Mono8"; break;
        case ARV_PIXEL_FORMAT_MONO_10: s.bytes_per_pixel = 2; s.shift = 2; format_name = "Mono10"; break;
        case ARV_PIXEL_FORMAT_MONO_12: s.bytes_per_pixel = 2; s.shift = 4; format_name = "Mono12"; break;
        case ARV_PIXEL_FORMAT_MONO_16: s.bytes_per_pixel = 2; s.shift = 8; format_name = "Mono16"; break;
        default:
            err = "camera " + addr + ": unsupported pixel format 0x" + [&] {
                char b[16];
                std::snprintf(b, sizeof b, "%08x", static_cast<unsigned>(s.format));
                return std::string(b);
            }();
            return false;
    }
    if (s.width <= 0 || s.height <= 0) {
        err = "camera " + addr + ": invalid image size";
        return false;
    }
    const guint payload = arv_camera_get_payload(s.camera, &e);
    if (e != nullptr) {
        err = "camera " + addr + ": cannot read the payload size: " + take_error(e);
        return false;
    }
    const std::size_t need = static_cast<std::size_t>(s.width) * static_cast<std::size_t>(s.height) *
                             static_cast<std::size_t>(s.bytes_per_pixel);
    buffer_size = std::max<std::size_t>(payload, need);
    return true;
}

// The stream, its socket buffer, and cfg_.buffers buffers of `buffer_size`.
bool GigECameraSource::create_stream(Session& s, std::size_t buffer_size, std::string& err) const {
    GError* e = nullptr;
    if (s.gv && !cfg_.packet_socket) arv_camera_gv_set_stream_options(s.camera, ARV_GV_STREAM_OPTION_PACKET_SOCKET_DISABLED);
    s.stream = arv_camera_create_stream(s.camera, nullptr, nullptr, &e);
    if (s.stream == nullptr) {
        err = "camera " + cfg_.address + ": cannot create the stream: " + take_error(e);
        return false;
    }
    if (ARV_IS_GV_STREAM(s.stream)) {
        // Each frame arrives as one burst of packets: with the plain UDP
        // socket the default receive buffer (~200 KB) overflows at 768x576.
        // Ask for several frames' worth; the kernel caps it at rmem_max.
        const std::size_t sockbuf = std::clamp<std::size_t>(buffer_size * 8, 1u << 20, 64u << 20);
        g_object_set(s.stream, "socket-buffer", ARV_GV_STREAM_SOCKET_BUFFER_FIXED, "socket-buffer-size",
                     static_cast<gint>(sockbuf), nullptr);
    }
    for (int i = 0; i < cfg_.buffers; ++i) arv_stream_push_buffer(s.stream, new_stream_buffer(buffer_size));
    return true;
}

bool GigECameraSource::start_acquisition(Session& s, std::string& err) {
    GError* e = nullptr;
    arv_camera_start_acquisition(s.camera, &e);
    if (e != nullptr) {
        err = "camera " + cfg_.address + ": cannot start acquisition: " + take_error(e);
        return false;
    }
    s.acquiring = true;
    s.started = now();
    // A slow camera (e.g. 1 fps) must not look lost between two frames.
    s.frame_timeout = cfg_.frame_timeout;
    const double fps = arv_camera_get_frame_rate(s.camera, &e);
    if (e != nullptr) g_clear_error(&e);
    else if (fps > 0 && std::isfinite(fps))
        s.frame_timeout = std::max(s.frame_timeout, std::chrono::milliseconds(static_cast<std::int64_t>(3000.0 / fps)));
    return true;
}

// "GigE ADDRESS (VENDOR MODEL SERIAL) WxH FORMAT[, packet N]"
std::string GigECameraSource::describe(const Session& s, const std::string& format_name, guint packet) const {
    auto str = [](const char* p) { return std::string(p != nullptr ? p : ""); };
    std::string vendor = str(arv_camera_get_vendor_name(s.camera, nullptr));
    std::string model = str(arv_camera_get_model_name(s.camera, nullptr));
    std::string serial = str(arv_camera_get_device_serial_number(s.camera, nullptr));
    if (serial.empty()) serial = str(arv_camera_get_device_id(s.camera, nullptr));
    std::string id = vendor;
    for (const std::string* part : {&model, &serial})
        if (!part->empty()) id += (id.empty() ? "" : " ") + *part;
    std::string d = "GigE " + cfg_.address + " (" + id + ") " + std::to_string(s.width) + "x" +
                    std::to_string(s.height) + " " + format_name;
    if (packet > 0) d += ", packet " + std::to_string(packet);
    return d;
}

void GigECameraSource::close_session(Session& s) {
    if (s.stream != nullptr) {
        guint64 completed = 0, failures = 0, underruns = 0;
        arv_stream_get_statistics(s.stream, &completed, &failures, &underruns);
        std::lock_guard lk(mu_);
        arv_completed_base_ += completed;
        arv_failures_base_ += failures;
        arv_underruns_base_ += underruns;
        arv_failures_now_ = 0;
        stats_.underruns = arv_underruns_base_;
    }
    if (s.device != nullptr && s.control_lost_handler != 0) g_signal_handler_disconnect(s.device, s.control_lost_handler);
    s.control_lost_handler = 0;
    s.device = nullptr;
    if (s.camera == nullptr && s.stream == nullptr) return;

    // Does the camera still answer? A dead one makes every GVCP command below
    // wait out Aravis' retries (~12 s in all): release it in the background.
    bool alive = true;
    if (s.camera != nullptr && arv_camera_is_gv_device(s.camera)) {
        const std::atomic<bool> never{false};
        alive = probe_gvcp(cfg_.address, std::chrono::milliseconds(200), never) != GvcpProbe::kNoAnswer;
    }
    ArvCamera* camera = std::exchange(s.camera, nullptr);
    ArvStream* stream = std::exchange(s.stream, nullptr);
    // AcquisitionStop only to a camera that answers and is still ours.
    const bool stop_acq = alive && s.acquiring && camera != nullptr && !control_lost_.load();
    s.acquiring = false;
    auto release = [camera, stream, stop_acq] {
        if (stop_acq) {
            GError* e = nullptr;
            arv_camera_stop_acquisition(camera, &e);  // best effort
            if (e != nullptr) g_clear_error(&e);
        }
        if (stream != nullptr) g_object_unref(stream);  // joins Aravis' stream thread, frees the buffers
        if (camera != nullptr) g_object_unref(camera);  // stops the heartbeat, releases control
    };
    if (alive) {
        release();
    } else {
        spdlog::info("GigE {}: camera not answering, releasing it in the background", cfg_.address);
        aravis_reap_async(std::move(release));
    }
}

void GigECameraSource::note_unusable(bool failed, const std::string& why, bool in_id_gap) {
    if (in_id_gap) ++unusable_since_delivery_;
    if (!unusable_streak_) {
        unusable_streak_ = true;
        spdlog::warn("GigE {}: dropping unusable frames: {}", cfg_.address, why);
    }
    std::lock_guard lk(mu_);
    if (failed)
        ++stats_.stream_errors;
    else
        ++stats_.rejected_frames;
    stats_.last_error = why;
}

void GigECameraSource::stream_session(Session& s) {
    unwrapper_.new_session();
    unusable_since_delivery_ = 0;  // the first frame of a session has no id gap
    SteadyTime last_progress = now();
    auto last_stats = last_progress;
    const auto first_frame_timeout = std::max<std::chrono::milliseconds>(s.frame_timeout, std::chrono::milliseconds(2000));
    while (!stop_requested()) {
        if (control_lost_.load(std::memory_order_acquire)) {
            std::lock_guard lk(mu_);
            stats_.last_error = "camera " + cfg_.address + ": control lost";
            spdlog::warn("GigE {}: control lost", cfg_.address);
            return;
        }
        ArvBuffer* buf = arv_stream_timeout_pop_buffer(
            s.stream, static_cast<guint64>(std::chrono::duration_cast<std::chrono::microseconds>(kPopTimeout).count()));
        const SteadyTime t = now();
        if (buf != nullptr) {
            const ArvBufferStatus status = arv_buffer_get_status(buf);
            if (status == ARV_BUFFER_STATUS_SUCCESS) {
                handle_buffer(s, buf);
                s.got_frame = true;
                last_progress = t;
            } else {
                note_unusable(true, "camera " + cfg_.address + ": incomplete buffer, frame " +
                                        std::to_string(arv_buffer_get_frame_id(buf)) + " (" +
                                        buffer_status_name(status) + ")");
            }
            arv_stream_push_buffer(s.stream, buf);  // always give it back
        }
        if (t - last_stats >= std::chrono::milliseconds(250)) {
            guint64 completed = 0, failures = 0, underruns = 0;
            arv_stream_get_statistics(s.stream, &completed, &failures, &underruns);
            std::lock_guard lk(mu_);
            stats_.underruns = arv_underruns_base_ + underruns;
            arv_failures_now_ = failures;
            last_stats = t;
        }
        const auto limit = s.got_frame ? s.frame_timeout : first_frame_timeout;
        if (t - last_progress > limit) {
            std::lock_guard lk(mu_);
            ++stats_.timeouts;
            stats_.last_error = "camera " + cfg_.address + ": no frame for " +
                                std::to_string(std::chrono::duration_cast<std::chrono::milliseconds>(limit).count()) +
                                " ms";
            spdlog::warn("GigE {}: {}", cfg_.address, stats_.last_error);
            return;
        }
    }
}

void GigECameraSource::handle_buffer(Session& s, void* buffer) {
    auto* buf = static_cast<ArvBuffer*>(buffer);
    const SteadyTime steady_now = now();
    const std::int64_t real_now_ns = g_get_real_time() * 1000;

    auto reject = [&](const std::string& why) { note_unusable(false, why); };
    const auto ptype = arv_buffer_get_payload_type(buf);
    if (ptype != ARV_BUFFER_PAYLOAD_TYPE_IMAGE && ptype != ARV_BUFFER_PAYLOAD_TYPE_EXTENDED_CHUNK_DATA) {
        reject("camera " + cfg_.address + ": buffer is not an image");
        return;
    }
    const int w = arv_buffer_get_image_width(buf);
    const int h = arv_buffer_get_image_height(buf);
    const ArvPixelFormat pf = arv_buffer_get_image_pixel_format(buf);
    std::size_t size = 0;
    const auto* data = static_cast<const std::uint8_t*>(arv_buffer_get_image_data(buf, &size));
    const std::size_t need = static_cast<std::size_t>(s.width) * static_cast<std::size_t>(s.height) *
                             static_cast<std::size_t>(s.bytes_per_pixel);
    if (w != s.width || h != s.height || pf != s.format || data == nullptr || size < need) {
        char fmt[64];
        std::snprintf(fmt, sizeof fmt, " format 0x%08x size %zu (expected ", static_cast<unsigned>(pf), size);
        char want[32];
        std::snprintf(want, sizeof want, " 0x%08x)", static_cast<unsigned>(s.format));
        reject("camera " + cfg_.address + ": unexpected frame " + std::to_string(w) + "x" + std::to_string(h) + fmt +
               std::to_string(s.width) + "x" + std::to_string(s.height) + want);
        return;
    }
    const auto idr = unwrapper_.next(arv_buffer_get_frame_id(buf));
    if (idr.duplicate) {
        // No id gap comes from a duplicate: counted as refused, not kept for the next gap.
        note_unusable(false, "camera " + cfg_.address + ": duplicate or out-of-order frame id", false);
        return;
    }
    // Ids in the gap that arrived unusable are counted already (stream errors, rejected).
    const std::uint64_t unseen = idr.missing > unusable_since_delivery_ ? idr.missing - unusable_since_delivery_ : 0;
    unusable_since_delivery_ = 0;
    if (unusable_streak_) {
        unusable_streak_ = false;
        spdlog::info("GigE {}: good frames again", cfg_.address);
    }

    Frame f;
    f.gray.create(s.height, s.width, CV_8UC1);
    {
    [[maybe_unused]] const TsanIgnoreScope tsan_ignore;  // reads of the Aravis buffer only
    if (s.bytes_per_pixel == 1) {
        std::memcpy(f.gray.data, data, need);
    } else {
        const std::size_t n = static_cast<std::size_t>(s.width) * static_cast<std::size_t>(s.height);
        std::uint8_t* out = f.gray.data;
        for (std::size_t i = 0; i < n; ++i) {
            const unsigned v = static_cast<unsigned>(data[2 * i]) | (static_cast<unsigned>(data[2 * i + 1]) << 8);
            out[i] = static_cast<std::uint8_t>(std::min(255u, v >> s.shift));
        }
    }
    }
    f.sequence = ++sequence_;
    f.camera_frame_id = idr.id;
    f.missing_before = unseen;
    f.capture_time = gige_detail::realtime_ns_to_steady(arv_buffer_get_system_timestamp(buf), steady_now, real_now_ns);
    {
        std::lock_guard lk(mu_);
        count_delivered(steady_now, unseen);
    }
    if (!stop_requested()) deliver(std::move(f));
}

}  // namespace seamtrack::service
