// Stage timing without a clock in vision/: the caller may pass a StageClock
// (the project's injectable clock, clock/clock.hpp: the service's steady
// clock, a fake in tests); the engine only asks it for the time between its
// stages and records the differences in the measurement.
// Results never depend on it.
#pragma once

#include <array>
#include <chrono>
#include <cstddef>
#include <cstdint>

#include "clock/clock.hpp"

namespace seamtrack::vision {

enum class Stage : std::uint8_t {
    kDetect = 0,  // a full detection (first lock, re-detection, lost)
    kEdges,       // tracking: pyramid and edges near the prediction
    kFilter,      // tracking: particle filter predict + weigh + resample
    kSearch,      // tracking: the narrowed MAP search and sub-pixel fit
    kCount
};
inline constexpr std::size_t kStageCount = static_cast<std::size_t>(Stage::kCount);
inline constexpr std::array<const char*, kStageCount> kStageNames{"detect", "edges", "filter", "search"};

// Milliseconds spent per stage in one frame; 0 = the stage did not run.
using StageTimes = std::array<double, kStageCount>;

// The one clock interface of the project; vision/ only reads the one it is handed.
using StageClock = seamtrack::Clock;

// Adds the time from construction to destruction to times[stage] (no-op without a clock).
class StageSpan {
public:
    StageSpan(const StageClock* clock, StageTimes& times, Stage stage)
        : clock_(clock), slot_(times[static_cast<std::size_t>(stage)]), t0_(clock ? clock->now() : SteadyTime{}) {}
    ~StageSpan() {
        if (clock_) slot_ += std::chrono::duration<double, std::milli>(clock_->now() - t0_).count();
    }
    StageSpan(const StageSpan&) = delete;
    StageSpan& operator=(const StageSpan&) = delete;

private:
    const StageClock* clock_;
    double& slot_;
    SteadyTime t0_;
};

}  // namespace seamtrack::vision
