// The production clock: std::chrono::steady_clock behind the Clock interface.
#pragma once

#include <memory>

#include "clock/clock.hpp"

namespace seamtrack {

class SteadyClock final : public Clock {
public:
    [[nodiscard]] SteadyTime now() const override { return std::chrono::steady_clock::now(); }
};

// A shared steady clock for defaulted constructor arguments.
inline std::shared_ptr<const Clock> steady_clock() {
    static const std::shared_ptr<const Clock> clock = std::make_shared<SteadyClock>();
    return clock;
}

}  // namespace seamtrack
