// The plain measurement the vision engine hands to the Modbus layer.
// protocol/ deliberately knows nothing about OpenCV or vision/.
#pragma once

#include <cstdint>

#include "protocol/clock.hpp"

namespace protocol {

enum class Mode : std::uint16_t { kDetecting = 0, kTracking = 1, kLost = 2 };

struct Measurement {
    std::uint64_t sequence = 0;      // engine sequence; must change with every new measurement
    std::uint32_t frame_id = 0;      // camera frame id
    SteadyTime capture_time{};       // steady-clock time the frame was captured (drives the age)
    bool found = false;              // lines found in this frame
    Mode mode = Mode::kDetecting;
    double groove_offset_mm = 0.0;       // at the torch row
    double calibration_offset_mm = 0.0;  // at the torch row
    double spacing_mm = 0.0;
    double heading_deg = 0.0;
    double curvature_per_m = 0.0;
    double confidence_groove = 0.0;       // 0..1
    double confidence_calibration = 0.0;  // 0..1
    double fps = 0.0;
    double latency_ms = 0.0;
    bool camera_connected = false;
    bool fault = false;
    std::uint16_t job = 0;                // the job the frame was processed with (register 27)
};

}  // namespace protocol
