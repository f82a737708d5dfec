// Commands written by the PLC into the command block (registers 64..70).
#pragma once

#include <cstdint>
#include <functional>

#include "protocol/clock.hpp"

namespace protocol {

enum class CommandKind : std::uint8_t {
    kEnable,           // value 0/1
    kForceRedetect,    // pulse (value 1)
    kResetCounters,    // pulse (value 1)
    kTravelSpeed,      // mm/s
    kExpectedSpacing,  // mm x100, 0 = auto
    kPlcHeartbeat,     // any value
    kJob,              // job number, 0..CommandLimits::job_count-1
};

struct Command {
    CommandKind kind{};
    std::uint16_t value = 0;
};

// Validation limits; a write outside them is refused with ILLEGAL_DATA_VALUE
// and changes nothing (for function 16: nothing of the whole request).
struct CommandLimits {
    std::uint16_t travel_speed_max_mm_s = 1000;        // 0..max accepted
    std::uint16_t expected_spacing_min_x100 = 100;     // 1.00 mm (0 = auto is always accepted)
    std::uint16_t expected_spacing_max_x100 = 50000;   // 500.00 mm
    std::uint16_t job_count = 1;                       // jobs configured: 0..job_count-1 accepted
};

// Current value of the command registers as seen by the server.
struct CommandState {
    bool enable = true;
    std::uint16_t travel_speed_mm_s = 0;
    std::uint16_t expected_spacing_x100 = 0;
    std::uint16_t plc_heartbeat = 0;
    std::uint16_t job = 0;                 // the job the PLC selected (register 70)
    std::uint32_t redetect_requests = 0;   // number of accepted force-redetect pulses
    std::uint32_t reset_requests = 0;      // number of accepted reset-counters pulses
    SteadyTime plc_heartbeat_changed{};    // last time the PLC heartbeat value changed
    // Last time enable went 0 -> 1 ({} = enabled from the start): only a
    // measurement captured at or after it can be valid (docs/registers.md, "Enable").
    SteadyTime enabled_since{};
};

// Called on the server thread for every accepted command register write, in
// address order, after the reply has been built. Must not block.
using CommandCallback = std::function<void(const Command&)>;

// True if `value` may be written to command register `address` (64..70).
[[nodiscard]] bool command_value_valid(std::uint16_t address, std::uint16_t value,
                                       const CommandLimits& limits);

}  // namespace protocol
