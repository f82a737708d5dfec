// What the engine says about one frame. Plain data; no OpenCV types.
#pragma once

#include <array>
#include <cstdint>

#include "vision/line_model.hpp"
#include "vision/stage_clock.hpp"

namespace seamtrack::vision {

enum class EngineMode : std::uint8_t { kDetecting = 0, kTracking = 1, kLost = 2 };

struct Measurement {
    std::uint64_t frame_id = 0;
    EngineMode mode = EngineMode::kDetecting;
    bool found = false;                   // a line pair was placed at all
    LinePairModel model;                  // both lines in the image
    std::array<double, 2> confidence{0, 0};  // per line: chance it lies within 2 px (index LineId)
    // Per line: how well the line itself was seen (coverage, contrast, fit), leaving out
    // rivals and the spacing. Low confidence with high support = seen, but ambiguous.
    std::array<double, 2> support{0, 0};
    std::array<double, 2> offset_mm{0, 0};   // lateral plate position at the torch row, + = right of cx
    double spacing_mm = 0;                // groove minus calibration at the torch row
    double heading_deg = 0;               // groove direction on the plate vs travel, + = drifting right
    double curvature_per_m = 0;           // groove path curvature on the plate, 1/m
    double torch_row = 0;                 // image row the mm figures refer to
    StageTimes stage_ms{};                // per stage, when the caller passed a StageClock
};

}  // namespace seamtrack::vision
