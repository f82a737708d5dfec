#include "service/daemon/systemd_notify.hpp"

#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <thread>

namespace seamtrack::service {

namespace {

const char* env(const char* name) {
    const char* v = std::getenv(name);
    return (v != nullptr && *v != '\0') ? v : nullptr;
}

}  // namespace

std::chrono::microseconds SystemdNotifier::parse_watchdog(const char* usec, const char* pid, long self_pid) {
    if (usec == nullptr) return std::chrono::microseconds(0);
    const std::string_view u(usec);
    std::uint64_t value = 0;
    const auto res = std::from_chars(u.data(), u.data() + u.size(), value);
    if (res.ec != std::errc() || res.ptr != u.data() + u.size() || u.empty() || value == 0 ||
        value > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max())) {
        return std::chrono::microseconds(0);
    }
    if (pid != nullptr) {
        const std::string_view p(pid);
        long owner = 0;
        const auto r = std::from_chars(p.data(), p.data() + p.size(), owner);
        if (r.ec != std::errc() || r.ptr != p.data() + p.size() || p.empty() || owner != self_pid) {
            return std::chrono::microseconds(0);  // meant for another process
        }
    }
    return std::chrono::microseconds(static_cast<std::int64_t>(value));
}

SystemdNotifier::SystemdNotifier() {
    watchdog_ = parse_watchdog(env("WATCHDOG_USEC"), env("WATCHDOG_PID"), static_cast<long>(::getpid()));
    if (const char* sock = env("NOTIFY_SOCKET")) open_socket(sock);
}

SystemdNotifier::SystemdNotifier(const std::string& notify_socket, std::chrono::microseconds watchdog_timeout)
    : watchdog_(watchdog_timeout.count() > 0 ? watchdog_timeout : std::chrono::microseconds(0)) {
    if (!notify_socket.empty()) open_socket(notify_socket);
}

SystemdNotifier::~SystemdNotifier() {
    if (fd_ >= 0) ::close(fd_);
}

void SystemdNotifier::open_socket(const std::string& path) {
    // Only filesystem paths and abstract names: systemd also allows "vsock:" (VMs), not used here.
    if (path.empty() || (path[0] != '/' && path[0] != '@')) return;
    sockaddr_un addr{};
    if (path.size() > sizeof(addr.sun_path) - (path[0] == '/' ? 1 : 0)) return;  // too long for sun_path
    addr.sun_family = AF_UNIX;
    std::memcpy(addr.sun_path, path.data(), path.size());
    if (path[0] == '@') addr.sun_path[0] = '\0';  // abstract namespace
    const std::size_t len = offsetof(sockaddr_un, sun_path) + path.size();
    const int fd = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    if (fd < 0) return;
    fd_ = fd;
    address_.assign(reinterpret_cast<const char*>(&addr), len);
}

bool SystemdNotifier::notify(std::string_view state) {
    if (fd_ < 0) return false;
    std::lock_guard lock(mutex_);
    const auto* addr = reinterpret_cast<const sockaddr*>(address_.data());
    // Never block the caller (the engine thread feeds the watchdog) for long:
    // when the receiver's queue is full, retry for at most ~100 ms, then drop.
    for (int attempt = 0; attempt < 100; ++attempt) {
        const ssize_t n = ::sendto(fd_, state.data(), state.size(), MSG_NOSIGNAL | MSG_DONTWAIT, addr,
                                   static_cast<socklen_t>(address_.size()));
        if (n >= 0) return static_cast<std::size_t>(n) == state.size();
        if (errno == EINTR) continue;
        if (errno != EAGAIN && errno != EWOULDBLOCK) return false;
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    return false;
}

namespace {

std::string status_line(std::string_view text) {
    std::string s = "STATUS=";
    for (const char c : text) s += (c == '\n' || c == '\r') ? ' ' : c;
    return s;
}

}  // namespace

bool SystemdNotifier::ready(std::string_view status) {
    if (status.empty()) return notify("READY=1");
    return notify("READY=1\n" + status_line(status));
}

bool SystemdNotifier::status(std::string_view text) { return notify(status_line(text)); }

bool SystemdNotifier::watchdog() { return notify("WATCHDOG=1"); }

bool SystemdNotifier::stopping(std::string_view status) {
    if (status.empty()) return notify("STOPPING=1");
    return notify("STOPPING=1\n" + status_line(status));
}

bool SystemdNotifier::extend_timeout(std::chrono::microseconds more) {
    return notify("EXTEND_TIMEOUT_USEC=" + std::to_string(more.count()));
}

}  // namespace seamtrack::service
