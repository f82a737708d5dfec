// The Modbus layer's time source (staleness, heartbeat, idle and byte
// timeouts) is the project's one injectable clock (clock/clock.hpp):
// production passes SteadyClock, tests seamtrack::FakeClock
// (clock/fake_clock.hpp), so time-based behaviour is tested without sleeping.
#pragma once

#include "clock/clock.hpp"
#include "clock/steady_clock.hpp"

namespace protocol {

using seamtrack::Clock;
using seamtrack::SteadyClock;
using seamtrack::SteadyTime;

}  // namespace protocol
