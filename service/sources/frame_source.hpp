// Where frames come from: a GigE Vision camera (Aravis), the simulated GigE
// camera (the default), or files. Every source runs its own acquisition thread
// and hands each new frame to a sink; it never queues frames itself.
#pragma once

#include <cstdint>
#include <functional>
#include <string>

#include "service/sources/frame.hpp"

namespace seamtrack::service {

enum class SourceState : std::uint8_t {
    kStopped,       // not started, or stopped
    kConnecting,    // opening the camera (first time or after a loss), backing off between tries
    kStreaming,     // frames are arriving
    kDisconnected,  // the camera was lost; a reconnect is pending
    kFinished,      // a finite source (files) delivered everything
};
const char* to_string(SourceState s);

struct SourceStats {
    SourceState state = SourceState::kStopped;
    bool connected = false;             // state == kStreaming
    std::string description;            // e.g. "GigE 127.0.0.1 (Aravis-Fake-GV01) 768x576 Mono8"
    std::uint64_t frames_delivered = 0; // frames handed to the sink
    std::uint64_t reconnects = 0;       // successful re-opens after a loss
    std::uint64_t connect_failures = 0; // failed open attempts
    std::uint64_t timeouts = 0;         // buffer waits that ended with no frame while streaming
    std::uint64_t stream_errors = 0;    // buffers that arrived but were unusable (failed status)
    std::uint64_t rejected_frames = 0;  // wrong size / pixel format / incomplete: dropped, not delivered
    std::uint64_t underruns = 0;        // Aravis stream statistics
    std::uint64_t missing_frames = 0;   // camera frame-id gaps
    double frame_rate_hz = 0;           // measured delivery rate (recent)
    std::string last_error;             // most recent problem, human readable ("" = none)
};

class FrameSource {
public:
    using Sink = std::function<void(Frame&&)>;
    virtual ~FrameSource() = default;
    // Starts the acquisition thread; `sink` is called on it for every frame.
    // Throws std::runtime_error when the source cannot exist at all (bad path,
    // bad config). A camera that is simply not there yet is not an error: the
    // source keeps trying, state kConnecting.
    virtual void start(Sink sink) = 0;
    // Stops and joins the thread (camera acquisition stopped). Idempotent; the
    // sink is not called after stop() returns.
    virtual void stop() = 0;
    // Thread-safe.
    virtual SourceStats stats() const = 0;
};

}  // namespace seamtrack::service
