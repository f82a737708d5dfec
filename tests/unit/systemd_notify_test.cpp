#include <gtest/gtest.h>

#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstddef>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <optional>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "service/daemon/systemd_notify.hpp"

namespace {

using seamtrack::service::SystemdNotifier;
using std::chrono::microseconds;

// A bound AF_UNIX datagram socket standing in for systemd's notify socket.
class FakeSystemd {
public:
    explicit FakeSystemd(bool abstract) {
        fd_ = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
        sockaddr_un addr{};
        addr.sun_family = AF_UNIX;
        socklen_t len = 0;
        if (abstract) {
            name_ = "@seamtrack-notify-test-" + std::to_string(::getpid()) + "-" + std::to_string(counter_++);
            std::memcpy(addr.sun_path, name_.data(), name_.size());
            addr.sun_path[0] = '\0';
            len = static_cast<socklen_t>(offsetof(sockaddr_un, sun_path) + name_.size());
        } else {
            char tmpl[] = "/tmp/seamtrack-notify-XXXXXX";
            dir_ = ::mkdtemp(tmpl);
            name_ = dir_ + "/notify";
            std::memcpy(addr.sun_path, name_.c_str(), name_.size() + 1);
            len = static_cast<socklen_t>(sizeof(addr));
        }
        bound_ = ::bind(fd_, reinterpret_cast<const sockaddr*>(&addr), len) == 0;
    }
    ~FakeSystemd() {
        ::close(fd_);
        if (!dir_.empty()) std::filesystem::remove_all(dir_);
    }
    bool bound() const { return bound_; }
    const std::string& name() const { return name_; }

    // The next datagram, or nullopt after `timeout_ms`.
    std::optional<std::string> receive(int timeout_ms = 1000) {
        pollfd p{fd_, POLLIN, 0};
        if (::poll(&p, 1, timeout_ms) != 1) return std::nullopt;
        char buf[4096];
        const ssize_t n = ::recv(fd_, buf, sizeof(buf), 0);
        if (n < 0) return std::nullopt;
        return std::string(buf, static_cast<std::size_t>(n));
    }

private:
    static inline int counter_ = 0;
    int fd_ = -1;
    bool bound_ = false;
    std::string dir_, name_;
};

// Sets/unsets an environment variable for one scope.
class ScopedEnv {
public:
    ScopedEnv(const char* name, const char* value) : name_(name) {
        if (const char* old = std::getenv(name)) old_ = old;
        if (value != nullptr) {
            ::setenv(name, value, 1);
        } else {
            ::unsetenv(name);
        }
    }
    ~ScopedEnv() {
        if (old_) {
            ::setenv(name_.c_str(), old_->c_str(), 1);
        } else {
            ::unsetenv(name_.c_str());
        }
    }

private:
    std::string name_;
    std::optional<std::string> old_;
};

TEST(SystemdNotify, DisabledWithoutNotifySocket) {
    const ScopedEnv sock("NOTIFY_SOCKET", nullptr);
    const ScopedEnv usec("WATCHDOG_USEC", nullptr);
    SystemdNotifier n;
    EXPECT_FALSE(n.enabled());
    EXPECT_FALSE(n.ready("up"));
    EXPECT_FALSE(n.watchdog());
    EXPECT_FALSE(n.status("x"));
    EXPECT_FALSE(n.stopping());
    EXPECT_EQ(n.watchdog_interval(), microseconds(0));
}

// Every message, to a path socket and to an abstract one (NOTIFY_SOCKET "@...").
class SystemdNotifySocket : public ::testing::TestWithParam<bool> {};  // parameter: abstract

TEST_P(SystemdNotifySocket, ReceivesEveryDatagram) {
    FakeSystemd systemd(GetParam());
    ASSERT_TRUE(systemd.bound());
    const ScopedEnv sock("NOTIFY_SOCKET", systemd.name().c_str());
    SystemdNotifier n;
    ASSERT_TRUE(n.enabled());
    EXPECT_TRUE(n.ready());
    EXPECT_EQ(systemd.receive(), "READY=1");
    EXPECT_TRUE(n.ready("camera connected"));
    EXPECT_EQ(systemd.receive(), "READY=1\nSTATUS=camera connected");
    EXPECT_TRUE(n.status("tracking\nline 2"));
    EXPECT_EQ(systemd.receive(), "STATUS=tracking line 2");
    EXPECT_TRUE(n.watchdog());
    EXPECT_EQ(systemd.receive(), "WATCHDOG=1");
    EXPECT_TRUE(n.extend_timeout(microseconds(3000000)));
    EXPECT_EQ(systemd.receive(), "EXTEND_TIMEOUT_USEC=3000000");
    EXPECT_TRUE(n.stopping());
    EXPECT_EQ(systemd.receive(), "STOPPING=1");
    EXPECT_TRUE(n.stopping("bye"));
    EXPECT_EQ(systemd.receive(), "STOPPING=1\nSTATUS=bye");
    EXPECT_FALSE(systemd.receive(50).has_value());
}

INSTANTIATE_TEST_SUITE_P(SystemdNotify, SystemdNotifySocket, ::testing::Bool(),
                         [](const ::testing::TestParamInfo<bool>& p) { return p.param ? "Abstract" : "Path"; });

TEST(SystemdNotify, SendFailsQuietlyWhenNobodyListens) {
    SystemdNotifier n("/nonexistent-dir/notify", microseconds(0));
    EXPECT_TRUE(n.enabled());
    EXPECT_FALSE(n.watchdog());
    SystemdNotifier relative("relative/path", microseconds(0));  // not a systemd address
    EXPECT_FALSE(relative.enabled());
}

TEST(SystemdNotify, ThreadSafeConcurrentSends) {
    FakeSystemd systemd(false);
    ASSERT_TRUE(systemd.bound());
    SystemdNotifier n(systemd.name(), microseconds(0));
    std::set<std::string> got;
    std::thread reader([&] {
        while (got.size() < 100) {
            auto d = systemd.receive(2000);
            if (!d) break;
            got.insert(*d);
        }
    });
    std::vector<std::thread> threads;
    std::atomic<int> sent{0};
    for (int t = 0; t < 4; ++t) {
        threads.emplace_back([&n, &sent, t] {
            for (int i = 0; i < 25; ++i) {
                std::string text = "t";
                text += std::to_string(t);
                text += '-';
                text += std::to_string(i);
                if (n.status(text)) ++sent;
            }
        });
    }
    for (auto& th : threads) th.join();
    reader.join();
    EXPECT_EQ(sent.load(), 100);
    EXPECT_EQ(got.size(), 100u);
    EXPECT_TRUE(got.count("STATUS=t3-24"));
}

TEST(SystemdNotify, FullQueueDoesNotBlockForLong) {
    FakeSystemd systemd(false);  // nobody reads: the queue fills (net.unix.max_dgram_qlen)
    ASSERT_TRUE(systemd.bound());
    SystemdNotifier n(systemd.name(), microseconds(0));
    const auto start = std::chrono::steady_clock::now();
    int failed = 0;
    for (int i = 0; i < 2000 && failed == 0; ++i) failed += n.watchdog() ? 0 : 1;
    EXPECT_EQ(failed, 1);
    EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(2));
    EXPECT_EQ(systemd.receive(), "WATCHDOG=1");
}

TEST(SystemdNotify, WatchdogUsecParsing) {
    EXPECT_EQ(SystemdNotifier::parse_watchdog("5000000", nullptr, 42), microseconds(5000000));
    EXPECT_EQ(SystemdNotifier::parse_watchdog("5000000", "42", 42), microseconds(5000000));
    EXPECT_EQ(SystemdNotifier::parse_watchdog("5000000", "43", 42), microseconds(0));  // another process's
    EXPECT_EQ(SystemdNotifier::parse_watchdog(nullptr, "42", 42), microseconds(0));
    EXPECT_EQ(SystemdNotifier::parse_watchdog("0", nullptr, 42), microseconds(0));
    EXPECT_EQ(SystemdNotifier::parse_watchdog("-5", nullptr, 42), microseconds(0));
    EXPECT_EQ(SystemdNotifier::parse_watchdog("5s", nullptr, 42), microseconds(0));
    EXPECT_EQ(SystemdNotifier::parse_watchdog("", nullptr, 42), microseconds(0));
    EXPECT_EQ(SystemdNotifier::parse_watchdog("5000000", "x", 42), microseconds(0));

    const ScopedEnv sock("NOTIFY_SOCKET", nullptr);
    const std::string self = std::to_string(::getpid());
    {
        const ScopedEnv usec("WATCHDOG_USEC", "2500000");
        const ScopedEnv pid("WATCHDOG_PID", self.c_str());
        SystemdNotifier n;
        EXPECT_EQ(n.watchdog_interval(), microseconds(2500000));
        EXPECT_EQ(n.recommended_ping_interval(), microseconds(1250000));
    }
    {
        const ScopedEnv usec("WATCHDOG_USEC", "2500000");
        const ScopedEnv pid("WATCHDOG_PID", "1");
        SystemdNotifier n;
        EXPECT_EQ(n.watchdog_interval(), microseconds(0));
    }
}

}  // namespace
