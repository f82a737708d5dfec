// 127.0.0.1 addresses for the tests' own sockets (clients, port probes).
#pragma once

#include <netinet/in.h>
#include <sys/socket.h>

#include <cstdint>

namespace seamtrack::test {

// 127.0.0.1:port (port 0: any, for bind).
inline sockaddr_in loopback_address(std::uint16_t port) {
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(port);
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    return a;
}

// connect(2) of `fd` to 127.0.0.1:port; true when connected.
inline bool connect_loopback(int fd, std::uint16_t port) {
    const sockaddr_in a = loopback_address(port);
    return ::connect(fd, reinterpret_cast<const sockaddr*>(&a), sizeof a) == 0;
}

}  // namespace seamtrack::test
