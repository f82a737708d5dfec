// The sd_notify protocol without libsystemd: datagrams ("READY=1",
// "STATUS=...", "WATCHDOG=1", "STOPPING=1") to the AF_UNIX socket named by
// $NOTIFY_SOCKET (a path, or an abstract socket when it starts with '@').
// Everything is a no-op when the variable is absent (not run by systemd, or
// the unit is not Type=notify). Thread-safe: any thread may call any method.
#pragma once

#include <chrono>
#include <mutex>
#include <string>
#include <string_view>

namespace seamtrack::service {

class SystemdNotifier {
public:
    // Reads NOTIFY_SOCKET, WATCHDOG_USEC and WATCHDOG_PID (the environment is
    // left as it is: children started later would inherit it).
    SystemdNotifier();
    // Explicit socket ("" = disabled) and watchdog timeout (0 = none), for tests.
    SystemdNotifier(const std::string& notify_socket, std::chrono::microseconds watchdog_timeout);
    ~SystemdNotifier();
    SystemdNotifier(const SystemdNotifier&) = delete;
    SystemdNotifier& operator=(const SystemdNotifier&) = delete;

    bool enabled() const { return fd_ >= 0; }

    // Each returns true when the datagram was sent (false: disabled or send failed).
    bool ready(std::string_view status = {});   // "READY=1" (+ "\nSTATUS=..." when given)
    bool status(std::string_view text);         // "STATUS=text" (newlines become spaces)
    bool watchdog();                            // "WATCHDOG=1"
    bool stopping(std::string_view status = {});// "STOPPING=1" (+ STATUS)
    // "EXTEND_TIMEOUT_USEC=..." : more time for a slow start/stop (systemd >= 236).
    bool extend_timeout(std::chrono::microseconds more);
    // Any state string, as sd_notify(3).
    bool notify(std::string_view state);

    // The unit's watchdog timeout from WATCHDOG_USEC (honoured only when
    // WATCHDOG_PID is absent or equals getpid()); 0 = no watchdog. Send
    // watchdog() at least every watchdog_interval() / 2.
    std::chrono::microseconds watchdog_interval() const { return watchdog_; }
    std::chrono::microseconds recommended_ping_interval() const { return watchdog_ / 2; }

    // WATCHDOG_USEC / WATCHDOG_PID interpretation (nullptr = unset), for tests.
    static std::chrono::microseconds parse_watchdog(const char* usec, const char* pid, long self_pid);

private:
    void open_socket(const std::string& path);

    int fd_ = -1;
    std::string address_;  // sockaddr_un bytes (sun_family + path), empty when disabled
    std::chrono::microseconds watchdog_{0};
    std::mutex mutex_;
};

}  // namespace seamtrack::service
