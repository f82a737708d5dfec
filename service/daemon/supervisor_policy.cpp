#include "service/daemon/supervisor_policy.hpp"

namespace seamtrack::service {

SupervisorVerdict evaluate(const SourceStats& camera, std::optional<SteadyTime> busy_since, SteadyTime now,
                           const DeliveryWatch& watch, const SupervisorLimits& limits) {
    SupervisorVerdict v;
    v.stalled = busy_since && now - *busy_since > limits.stall_limit;
    v.camera_connected = camera.connected;
    v.watch = watch;
    const std::uint64_t bad = camera.rejected_frames + camera.stream_errors;
    if (camera.frames_delivered != watch.seen_delivered || bad < watch.bad_at_delivery) {
        v.watch.seen_delivered = camera.frames_delivered;
        v.watch.bad_at_delivery = bad;
        v.watch.last_delivery = now;
    }
    v.since_delivery = std::chrono::duration_cast<std::chrono::milliseconds>(now - v.watch.last_delivery);
    // The camera streams, but only frames nobody can use: say "fault", not just "stale".
    v.bad_frames_only = camera.connected && bad > v.watch.bad_at_delivery &&
                        now - v.watch.last_delivery > limits.bad_frames_limit;
    return v;
}

ResultFlagging flag_last_result(protocol::Measurement& last, const SupervisorVerdict& verdict) {
    ResultFlagging r;
    if (verdict.stalled && !last.fault) {
        last.fault = true;
        r.changed = true;
    }
    if (!verdict.camera_connected && last.camera_connected) {
        last.camera_connected = false;
        r.changed = true;
    }
    if (verdict.bad_frames_only && !last.fault) {
        last.fault = true;
        r.flagged_bad_frames = true;
        r.changed = true;
    }
    return r;
}

}  // namespace seamtrack::service
