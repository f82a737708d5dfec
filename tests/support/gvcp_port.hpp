// The GigE Vision control port (GVCP, UDP 3956 on 127.0.0.1) that camera
// tests serve a camera on: an exclusive file lock shared by every test process
// that does, and a bounded wait for the port to be free.
#pragma once

#include <fcntl.h>
#include <netinet/in.h>
#include <sys/file.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <thread>

#include "tests/support/loopback.hpp"

namespace seamtrack::test {

// Exclusive use of the GVCP port across test processes (waits at most 2 minutes).
class GvcpPortLock {
public:
    GvcpPortLock() {
        using namespace std::chrono_literals;
        fd_ = ::open("/tmp/seamtrack-gvcp-3956.lock", O_CREAT | O_RDWR | O_CLOEXEC, 0666);
        if (fd_ >= 0) {
            const auto end = std::chrono::steady_clock::now() + 120s;
            while (::flock(fd_, LOCK_EX | LOCK_NB) != 0 && std::chrono::steady_clock::now() < end)
                std::this_thread::sleep_for(50ms);
        }
    }
    ~GvcpPortLock() {
        if (fd_ >= 0) ::close(fd_);
    }
    GvcpPortLock(const GvcpPortLock&) = delete;
    GvcpPortLock& operator=(const GvcpPortLock&) = delete;

private:
    int fd_ = -1;
};

// True when nobody has UDP 127.0.0.1:3956 bound (we could bind it).
inline bool gvcp_port_free() {
    const int s = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    if (s < 0) return false;
    sockaddr_in a = loopback_address(3956);
    const bool ok = ::bind(s, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
    ::close(s);
    return ok;
}

inline bool wait_gvcp_port_free(std::chrono::seconds limit = std::chrono::seconds(20)) {
    const auto end = std::chrono::steady_clock::now() + limit;
    while (!gvcp_port_free()) {
        if (std::chrono::steady_clock::now() > end) return false;
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    return true;
}

}  // namespace seamtrack::test
