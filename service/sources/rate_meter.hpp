// Delivered-frame rate of a source, over windows of at least one second.
#pragma once

#include <chrono>
#include <cstdint>
#include <optional>

#include "clock/clock.hpp"

namespace seamtrack::service {

class RateMeter {
public:
    using Time = SteadyTime;
    void reset(Time now) {
        start_ = now;
        frames_ = 0;
    }
    // Counts one frame at `now`; returns the rate when a window of >= 1 s closed (and starts the next).
    std::optional<double> tick(Time now) {
        ++frames_;
        const auto span = now - start_;
        if (span < std::chrono::seconds(1)) return std::nullopt;
        const double hz = static_cast<double>(frames_) / std::chrono::duration<double>(span).count();
        reset(now);
        return hz;
    }

private:
    Time start_{};
    std::uint64_t frames_ = 0;
};

}  // namespace seamtrack::service
