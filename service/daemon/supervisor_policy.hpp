// What the pipeline's supervisor decides on each look, as pure functions of
// what it saw and the time (like protocol/connection_policy): is the engine
// stalled, is the camera there, does it deliver only unusable frames, and
// which bits of the last published result that changes. The supervisor thread
// (pipeline.cpp) only gathers the inputs, calls these and acts; the tests
// drive them with made-up times, no thread and no sleep.
#pragma once

#include <chrono>
#include <cstdint>
#include <optional>

#include "clock/clock.hpp"
#include "protocol/measurement.hpp"
#include "service/sources/frame_source.hpp"

namespace seamtrack::service {

struct SupervisorLimits {
    std::chrono::milliseconds stall_limit{500};       // one frame longer than this = engine stalled
    std::chrono::milliseconds bad_frames_limit{100};  // only unusable frames this long = fault
};

// What the supervisor remembers between two looks: when the source last
// delivered a frame, and how many it had thrown away (incomplete, wrong size
// or format) by then.
struct DeliveryWatch {
    std::uint64_t seen_delivered = 0;
    std::uint64_t bad_at_delivery = 0;
    SteadyTime last_delivery{};
};

struct SupervisorVerdict {
    bool stalled = false;           // the engine has been on one frame for longer than the stall limit
    bool camera_connected = false;  // as the source says
    bool bad_frames_only = false;   // the camera streams, but nothing usable for longer than the limit
    std::chrono::milliseconds since_delivery{0};  // since the source last delivered a frame
    DeliveryWatch watch;            // to pass to the next evaluate()
};

// busy_since: when the engine began its current frame; nullopt = idle.
[[nodiscard]] SupervisorVerdict evaluate(const SourceStats& camera, std::optional<SteadyTime> busy_since,
                                         SteadyTime now, const DeliveryWatch& watch, const SupervisorLimits& limits);

// How the verdict changes the last published result.
struct ResultFlagging {
    bool changed = false;             // re-publish it
    bool flagged_bad_frames = false;  // the fault bit was set because only unusable frames arrive
};
// A flow that stopped must not leave the last result looking healthy: sets its
// fault bit (stalled, or only unusable frames) and clears its camera bit (lost).
ResultFlagging flag_last_result(protocol::Measurement& last, const SupervisorVerdict& verdict);

}  // namespace seamtrack::service
