// Is a GigE Vision camera answering at an IPv4 address? One GVCP discovery
// sent unicast to its control port, before the grab thread hands the address
// to Aravis: arv_camera_new() on an absent camera blocks for ~2.5 s (GVCP
// retries), and every GVCP command to a camera that died waits out Aravis'
// retries (~12 s in all).
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <string>

namespace seamtrack::service {

enum class GvcpProbe : std::uint8_t {
    kAnswered,  // a DISCOVERY_ACK came back
    kNoAnswer,  // none within the limit, or the port is unreachable
    kNotAnIp,   // not an IPv4 literal (a device id: Aravis resolves it), or no socket
    kStopped,   // `stop` was set while waiting
};

// One GVCP DISCOVERY_CMD to address:3956, waiting up to `limit` for the
// DISCOVERY_ACK in short slices so that `stop` is seen promptly.
GvcpProbe probe_gvcp(const std::string& address, std::chrono::milliseconds limit, const std::atomic<bool>& stop);

}  // namespace seamtrack::service
