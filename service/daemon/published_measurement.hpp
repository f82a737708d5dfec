// The one conversion from what the engine measured (vision::Measurement) to
// what the PLC is served (protocol::Measurement), and the published form of a
// frame refused before the engine. protocol/ knows nothing of vision/, so the
// service is where the two meet.
#pragma once

#include <cstdint>

#include "clock/clock.hpp"
#include "protocol/measurement.hpp"
#include "vision/measurement.hpp"

namespace seamtrack::service {

protocol::Mode to_protocol(vision::EngineMode m);
vision::EngineMode to_engine_mode(protocol::Mode m);

// Which frame a published result is about.
struct FrameStamp {
    std::uint64_t sequence = 0;  // the pipeline's own count of published results
    std::uint32_t frame_id = 0;  // the camera's frame id (low 32 bits)
    SteadyTime capture_time{};
};

// A result of the engine: found only when publishing is enabled and both lines
// are at least min_confidence; camera connected (a frame just came from it), no
// fault. fps and latency_ms are left to the caller.
protocol::Measurement to_published(const vision::Measurement& m, const FrameStamp& stamp, bool enabled,
                                   double min_confidence);

// A frame refused before the engine (wrong size or type): a fresh "fault,
// nothing found" for the PLC, not silence.
protocol::Measurement refused_frame(const FrameStamp& stamp);

}  // namespace seamtrack::service
