// The one injectable monotonic clock of the project, shared by protocol/
// (staleness, heartbeat, idle timeouts), service/ (pipeline, supervisor,
// sources) and the engine's stage timing (vision::StageClock is this
// interface: vision/ only reads a clock it is handed, it has none of its own).
// Production code passes SteadyClock (clock/steady_clock.hpp), tests a
// FakeClock (clock/fake_clock.hpp), so time-based behaviour is tested without
// sleeping. Header-only and dependency-free, so every layer may include it.
#pragma once

#include <chrono>

namespace seamtrack {

// A point on the steady clock (the capture time of a frame, a deadline, ...).
using SteadyTime = std::chrono::steady_clock::time_point;

class Clock {
public:
    virtual ~Clock() = default;
    [[nodiscard]] virtual SteadyTime now() const = 0;
};

}  // namespace seamtrack
