// A GigE Vision camera through Aravis: one grab thread opens the camera by IP
// address, configures it, streams, detects loss (control-lost or no frame for
// `frame_timeout`) and reconnects with exponential backoff until stop().
//
// Loss detection: Aravis' control-lost signal (heartbeat thread; only sets a
// flag), or no good frame for max(frame_timeout, 3 frame periods) while
// streaming (2 s grace for the first frame after a (re)connect). Then state
// kDisconnected, teardown, and re-open after reconnect_initial; failed opens
// back off reconnect_initial * 2^n up to reconnect_max (state kConnecting).
// Before calling arv_camera_new() on an IPv4 address the grab thread sends one
// GVCP discovery (<= 300 ms, gvcp_probe.hpp): an absent camera then costs no
// 2.5 s Aravis timeout and stop() stays quick. A camera that no longer answers is released
// on a background thread (aravis_reap_async), since each GVCP command to it
// waits out Aravis' retries.
// stats().timeouts counts sessions ended by the frame timeout.
//
// Pixel formats: Mono8 is copied as is; the unpacked 16-bit containers Mono10,
// Mono12 and Mono16 (little endian) are converted to 8 bit by a right shift of
// 2, 4 or 8 bits. Every other format (packed, Bayer, colour) is refused at
// configure time with a clear last_error (counted as a connect failure), and a
// buffer that arrives in a format other than the configured one is rejected.
//
// Unusable buffers are dropped and handed back to Aravis, never delivered:
// a failed status (missing packets, timeout, payload larger than the buffer)
// counts in stats().stream_errors, a complete buffer of the wrong size, pixel
// format or payload type in rejected_frames; last_error says which. Such
// frames are not counted a second time in missing_frames (which counts frame
// ids never seen at all). One log line when unusable buffers start, one when
// good frames resume. A refused complete buffer still proves the camera is
// streaming (no frame timeout); failed buffers do not.
#pragma once

#include <atomic>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <string>

#include "service/sources/threaded_source.hpp"

namespace seamtrack::service {

struct GigECameraConfig {
    std::string address;                 // IPv4 (e.g. "127.0.0.1") or Aravis device id
    std::string pixel_format = "Mono8";  // Mono8 | Mono10 | Mono12 | Mono16
    double exposure_us = -1, gain = -1, frame_rate_hz = -1;  // < 0: leave as is
    int roi_x = 0, roi_y = 0, roi_width = 0, roi_height = 0; // w/h 0 = full (max at the offset)
    int packet_size = 0;                 // 0 = auto negotiate (arv_camera_gv_auto_packet_size)
    int buffers = 8;
    // Aravis receives GVSP through a raw packet socket when the process may
    // (root / CAP_NET_RAW), else through a plain UDP socket; false forces the
    // UDP socket (what a service without CAP_NET_RAW always gets).
    bool packet_socket = true;
    std::chrono::milliseconds frame_timeout{500}, reconnect_initial{250}, reconnect_max{4000};
};

namespace gige_detail {

// Unwraps the camera's frame ids to 64 bits and finds gaps.
// GigE Vision 1.x block ids are 16-bit, 0 is invalid and skipped after the
// wrap (65535 -> 1); a camera that does send 0 is detected (the first 0 seen)
// and from then on 0 counts as a regular id. Ids above 0xFFFF (GEV 2 extended
// ids) are taken as 64-bit as they are.
// Unwrapped id = epoch * 65536 + raw, so 65535 is followed by 65537.
class FrameIdUnwrapper {
public:
    struct Result {
        std::uint64_t id = 0;       // unwrapped
        std::uint64_t missing = 0;  // frames lost between the previous id and this one
        bool duplicate = false;     // same or older id than the previous one (within half a cycle)
    };
    Result next(std::uint64_t raw);
    // A new session (reconnect, the camera may have restarted its count):
    // the next id is re-based above every id returned so far, missing = 0.
    void new_session();
    std::uint64_t last() const { return last_; }

private:
    bool have_last_ = false;
    bool rebase_ = false;
    bool zero_seen_ = false;
    int backward_count_ = 0;
    std::uint64_t last_raw_ = 0;
    std::uint64_t last_ = 0;       // last unwrapped id
    std::uint64_t epoch_base_ = 0; // multiple of 65536 added to raw 16-bit ids
};

// Delay before connect attempt number `failures` (0 = after the first failure):
// initial * 2^failures, capped at max_delay. Never below 1 ms.
std::chrono::milliseconds backoff_delay(std::uint64_t failures, std::chrono::milliseconds initial,
                                        std::chrono::milliseconds max_delay);

// Host realtime ns (arv_buffer_get_system_timestamp) to the steady clock:
// steady_now - (realtime_now - system_ns), never later than steady_now;
// steady_now when system_ns is 0 or more than 10 s away from realtime_now.
SteadyTime realtime_ns_to_steady(std::uint64_t system_ns, SteadyTime steady_now, std::int64_t realtime_now_ns);

}  // namespace gige_detail

class GigECameraSource : public ThreadedSource {
public:
    explicit GigECameraSource(GigECameraConfig cfg);
    ~GigECameraSource() override;

    // Throws std::runtime_error on a bad config (empty address, unsupported
    // pixel format, buffers < 1, negative ROI) or when already started.
    void start(Sink sink) override;

    const GigECameraConfig& config() const { return cfg_; }

    struct Session;  // Aravis objects of one connection (grab thread only)

private:
    void run() override;
    void on_stopped() override;
    void complete_stats(SourceStats& s) const override;
    // The steps of open_session(): false with `err` set when the attempt failed.
    bool open_session(Session& s, std::string& err);
    bool connect(Session& s, std::string& err);
    bool set_format_and_region(Session& s, std::string& err) const;
    void apply_optional_settings(Session& s);
    unsigned negotiate_packet_size(Session& s);
    bool read_back_format(Session& s, std::string& format_name, std::size_t& buffer_size, std::string& err) const;
    bool create_stream(Session& s, std::size_t buffer_size, std::string& err) const;
    bool start_acquisition(Session& s, std::string& err);
    std::string describe(const Session& s, const std::string& format_name, unsigned packet) const;
    void close_session(Session& s);
    void stream_session(Session& s);
    void handle_buffer(Session& s, void* buffer);  // ArvBuffer*
    void set_state(SourceState st);
    void note_error(const std::string& msg);

    GigECameraConfig cfg_;
    std::atomic<bool> control_lost_{false};

    // Guarded by mu_ (with the stats).
    std::uint64_t arv_completed_base_ = 0, arv_failures_base_ = 0, arv_underruns_base_ = 0;
    std::uint64_t arv_failures_now_ = 0;

    // Grab-thread only.
    gige_detail::FrameIdUnwrapper unwrapper_;
    std::uint64_t sequence_ = 0;
    bool ever_streamed_ = false;
    // Failed or refused buffers since the last delivered frame: their ids lie in
    // the next delivered frame's id gap and are counted already (stream_errors,
    // rejected_frames), so they are not counted again as missing.
    std::uint64_t unusable_since_delivery_ = 0;
    bool unusable_streak_ = false;  // logging: one line when unusable buffers start, one when good ones resume
    // failed: a failed buffer status (stream_errors), else refused (rejected_frames).
    void note_unusable(bool failed, const std::string& why, bool in_id_gap = true);
};

}  // namespace seamtrack::service
