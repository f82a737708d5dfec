// One camera frame as the service passes it from a source to the engine.
#pragma once

#include <cstdint>
#include <memory>

#include <opencv2/core/mat.hpp>

#include "clock/clock.hpp"  // seamtrack::SteadyTime
#include "vision/tracking_engine.hpp"

namespace seamtrack::service {

struct Frame {
    cv::Mat gray;                        // CV_8UC1, owns its pixels (never a view into a camera buffer)
    std::uint64_t sequence = 0;          // the source's own count of delivered frames, 1, 2, ... never wraps
    std::uint64_t camera_frame_id = 0;   // the camera's number, unwrapped to 64 bits (GigE ids are 16-bit)
    SteadyTime capture_time{};           // best estimate of when the frame was captured, steady clock
    std::uint64_t missing_before = 0;    // frames the camera/stream lost just before this one (id gaps)
    // A replayed recording (FileSource on a recording folder): `sequence` is then the id the
    // live engine was given, and these are what it had, so the replay is exact.
    double travel_mm = -1;                                    // <0: as live (PLC speed or default)
    bool engine_reset = false;                                // reset the engine before this frame
    std::shared_ptr<const vision::EngineState> engine_state;  // restore this before the frame
};

}  // namespace seamtrack::service
