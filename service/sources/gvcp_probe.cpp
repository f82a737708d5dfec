#include "service/sources/gvcp_probe.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>

#include "clock/steady_clock.hpp"

namespace seamtrack::service {

GvcpProbe probe_gvcp(const std::string& address, std::chrono::milliseconds limit, const std::atomic<bool>& stop) {
    in_addr ip{};
    if (inet_pton(AF_INET, address.c_str(), &ip) != 1) return GvcpProbe::kNotAnIp;
    const int fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
    if (fd < 0) return GvcpProbe::kNotAnIp;  // let Aravis try and report
    sockaddr_in dst{};
    dst.sin_family = AF_INET;
    dst.sin_port = htons(3956);
    dst.sin_addr = ip;
    // GVCP header: key 0x42, flags 0x11 (ack required, broadcast ack allowed),
    // command 0x0002 DISCOVERY_CMD, length 0, request id 0x5353.
    const unsigned char cmd[8] = {0x42, 0x11, 0x00, 0x02, 0x00, 0x00, 0x53, 0x53};
    GvcpProbe result = GvcpProbe::kNoAnswer;
    if (::sendto(fd, cmd, sizeof cmd, 0, reinterpret_cast<const sockaddr*>(&dst), sizeof dst) == sizeof cmd) {
        const SteadyClock clock;  // real time: the waits are poll() timeouts
        const SteadyTime end = clock.now() + limit;
        while (result == GvcpProbe::kNoAnswer) {
            if (stop.load()) {
                result = GvcpProbe::kStopped;
                break;
            }
            const SteadyTime now = clock.now();
            if (now >= end) break;
            pollfd pfd{fd, POLLIN, 0};
            const int slice = static_cast<int>(std::min<std::int64_t>(
                25, std::chrono::duration_cast<std::chrono::milliseconds>(end - now).count() + 1));
            if (::poll(&pfd, 1, slice) > 0) {
                unsigned char ack[600];
                const ssize_t n = ::recv(fd, ack, sizeof ack, 0);
                // ACK header: status(2) answer 0x0003 DISCOVERY_ACK, length(2), id(2).
                if (n >= 8 && ack[2] == 0x00 && ack[3] == 0x03) result = GvcpProbe::kAnswered;
                else if (n < 0 && errno == ECONNREFUSED) break;  // ICMP port unreachable: nobody there
            }
        }
    }
    ::close(fd);
    return result;
}

}  // namespace seamtrack::service
