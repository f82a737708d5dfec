// The systemd watchdog end to end: seamtrackd with NOTIFY_SOCKET/WATCHDOG_USEC
// pointing at this test, and its engine thread made to hang for 1.5 s: the
// test-only build seamtrackd_stall_test_bin (seamtrackd's main plus the hook in
// stall_injection/engine_stall_hook.cpp, SEAMTRACK_TEST_ENGINE_STALL=AFTER_MS:FOR_MS;
// the shipped seamtrackd has no such hook). The WATCHDOG=1 pings must stop while
// the engine is stalled (so systemd would restart a service that stays stuck),
// the PLC must see the fault bit and valid 0 (never both valid and fault), and
// /healthz must say 503; afterwards pings, health and valid results come back.
#include <gtest/gtest.h>

#include <sys/un.h>

#include <csignal>
#include <cstring>
#include <ctime>
#include <fstream>
#include <iterator>

#include "daemon_test_support.hpp"

using namespace seamtrack::test;
namespace reg = protocol::reg;
namespace sb = protocol::status_bit;
using SteadyClock = std::chrono::steady_clock;

namespace {

double ms(SteadyClock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); }

std::string file_bytes(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// The notify socket of a fake systemd: READY=1 and WATCHDOG=1 as they arrive,
// each at the kernel's time of arrival (SO_TIMESTAMPNS): a ping's time is when
// seamtrackd sent it, not when the test's loop (slow under a sanitizer) got to it.
class NotifySocket {
public:
    explicit NotifySocket(const std::string& path) {
        fd_ = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
        if (fd_ < 0) return;
        sockaddr_un addr{};
        addr.sun_family = AF_UNIX;
        std::snprintf(addr.sun_path, sizeof addr.sun_path, "%s", path.c_str());
        bound_ = ::bind(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0;
        timeval tv{0, 5000};
        ::setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
        const int on = 1;
        ::setsockopt(fd_, SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof on);
    }
    ~NotifySocket() {
        if (fd_ >= 0) ::close(fd_);
    }
    NotifySocket(const NotifySocket&) = delete;
    NotifySocket& operator=(const NotifySocket&) = delete;
    bool open() const { return fd_ >= 0; }
    bool bound() const { return bound_; }

    std::vector<SteadyClock::time_point> pings;  // every WATCHDOG=1
    bool ready() const { return ready_; }  // READY=1 came
    // READY=1 came more than `d` ago.
    bool ready_longer_than(SteadyClock::duration d) const { return ready_ && SteadyClock::now() - ready_at_ > d; }

    // Reads every queued datagram (the first waits up to 5 ms).
    void receive() {
        for (int flags = 0;; flags = MSG_DONTWAIT) {
            char buf[256];
            alignas(cmsghdr) char ctl[CMSG_SPACE(sizeof(timespec))];
            iovec iov{buf, sizeof buf - 1};
            msghdr mh{};
            mh.msg_iov = &iov;
            mh.msg_iovlen = 1;
            mh.msg_control = ctl;
            mh.msg_controllen = sizeof ctl;
            const ssize_t n = ::recvmsg(fd_, &mh, flags);
            if (n <= 0) return;
            const auto at = arrival(mh);
            const std::string msg(buf, static_cast<std::size_t>(n));
            if (msg.find("READY=1") != std::string::npos && !ready_) {
                ready_ = true;
                ready_at_ = at;
            }
            if (msg.find("WATCHDOG=1") != std::string::npos) pings.push_back(at);
        }
    }

private:
    // When the datagram of `mh` arrived, on the steady clock (now when it carries no time).
    static SteadyClock::time_point arrival(msghdr& mh) {
        auto at = SteadyClock::now();
        for (cmsghdr* c = CMSG_FIRSTHDR(&mh); c != nullptr; c = CMSG_NXTHDR(&mh, c)) {
            if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SCM_TIMESTAMPNS) {
                timespec arrived{};
                std::memcpy(&arrived, CMSG_DATA(c), sizeof arrived);
                timespec real_now{};
                ::clock_gettime(CLOCK_REALTIME, &real_now);
                const auto waited = std::chrono::seconds(real_now.tv_sec - arrived.tv_sec) +
                                    std::chrono::nanoseconds(real_now.tv_nsec - arrived.tv_nsec);
                if (waited > 0s && waited < 10s) at -= std::chrono::duration_cast<SteadyClock::duration>(waited);
            }
        }
        return at;
    }

    int fd_ = -1;
    bool bound_ = false;
    bool ready_ = false;
    SteadyClock::time_point ready_at_{};  // the first READY=1
};

// What the PLC (and /healthz, while the fault bit is up) showed over the run.
struct PlcView {
    int reads = 0, valid_and_fault = 0, fault_reads = 0, valid_reads_after = 0;
    std::optional<SteadyClock::time_point> first_fault, healthz_503, valid_after_fault;

    void observe(const std::vector<std::uint16_t>& r, SteadyClock::time_point now, std::uint16_t http_port) {
        ++reads;
        const bool valid = bit(r, sb::valid), fault = bit(r, sb::fault);
        if (valid && fault) ++valid_and_fault;
        if (fault) {
            ++fault_reads;
            if (!first_fault) first_fault = now;
            if (!healthz_503) {
                const auto h = seamtrack::test::http::fetch(http_port, "/healthz");
                if (h && h->status == 503) healthz_503 = now;
            }
        }
        if (first_fault && !fault && valid) {
            ++valid_reads_after;
            if (!valid_after_fault) valid_after_fault = now;
        }
    }
};

// The longest silence of the watchdog, and the longest before the stall (ending
// 600 ms before the first fault).
struct PingGaps {
    double max = 0, max_before = 0;
};
PingGaps ping_gaps(const std::vector<SteadyClock::time_point>& pings, std::optional<SteadyClock::time_point> first_fault) {
    PingGaps g;
    for (std::size_t i = 1; i < pings.size(); ++i) {
        const double gap = ms(pings[i] - pings[i - 1]);
        g.max = std::max(g.max, gap);
        if (first_fault && pings[i] < *first_fault - 600ms) g.max_before = std::max(g.max_before, gap);
    }
    return g;
}

}  // namespace

// The stall injection is a test build's: the shipped seamtrackd does not even
// contain the name of its setting, the test-only binary does.
TEST(SeamtrackdWatchdog, TheShippedBinaryHasNoStallInjection) {
    const std::string hook = "SEAMTRACK_TEST_ENGINE_STALL";
    const std::string shipped = file_bytes(bin_dir() + "/seamtrackd");
    const std::string test_bin = file_bytes(bin_dir() + "/seamtrackd_stall_test_bin");
    ASSERT_GT(shipped.size(), 100000u) << bin_dir() + "/seamtrackd";
    ASSERT_GT(test_bin.size(), 100000u) << bin_dir() + "/seamtrackd_stall_test_bin";
    EXPECT_EQ(shipped.find(hook), std::string::npos) << "the shipped seamtrackd reads " << hook;
    EXPECT_NE(test_bin.find(hook), std::string::npos);
}

TEST(SeamtrackdWatchdog, AStalledEngineStopsTheWatchdogPingsAndDropsValidThenRecovers) {
    const std::string dir = temp_dir("watchdog");
    const std::string sock_path = dir + "/notify.sock";
    NotifySocket systemd(sock_path);
    ASSERT_TRUE(systemd.open());
    ASSERT_TRUE(systemd.bound());

    write_file(dir + "/seamtrack.yaml", kStillSceneYaml);
    const std::uint16_t modbus_port = free_port(), http_port = free_port();
    ChildProcess proc;
    const auto t0 = SteadyClock::now();
    proc.start({"/usr/bin/env", "NOTIFY_SOCKET=" + sock_path, "WATCHDOG_USEC=400000",
                "SEAMTRACK_TEST_ENGINE_STALL=5000:1500", bin_dir() + "/seamtrackd_stall_test_bin", "--config",
                dir + "/seamtrack.yaml", "--modbus-listen", "127.0.0.1:" + std::to_string(modbus_port),
                "--http-listen", "127.0.0.1:" + std::to_string(http_port)},
               dir + "/seamtrackd.log");

    MockPlc plc(modbus_port);
    bool connected = false;
    PlcView v;
    auto next_poll = SteadyClock::now();
    // 12 s from READY=1 (a sanitizer build can take seconds to start on a busy
    // machine), at most 40 s in all.
    while (SteadyClock::now() - t0 < 40s && !systemd.ready_longer_than(12s) &&
           !(v.valid_after_fault && SteadyClock::now() - *v.valid_after_fault > 1s)) {
        systemd.receive();
        const auto now = SteadyClock::now();
        if (now < next_poll) continue;
        next_poll = now + 20ms;
        if (!connected) {
            connected = plc.connect();
            continue;
        }
        if (const auto r = plc.read_all()) v.observe(*r, now, http_port);
    }

    const std::vector<SteadyClock::time_point>& pings = systemd.pings;
    const PingGaps gaps = ping_gaps(pings, v.first_fault);
    std::printf(
        "[ measured ] watchdog pings %zu, longest gap %.0f ms (before the stall %.0f ms); fault seen after %.0f ms"
        " of run, %d of %d reads; valid again %.0f ms after the first fault\n",
        pings.size(), gaps.max, gaps.max_before, v.first_fault ? ms(*v.first_fault - t0) : -1.0, v.fault_reads, v.reads,
        v.first_fault && v.valid_after_fault ? ms(*v.valid_after_fault - *v.first_fault) : -1.0);
    EXPECT_TRUE(systemd.ready()) << "no READY=1\n" << proc.log();
    ASSERT_TRUE(v.first_fault.has_value()) << "the stalled engine never set the fault bit\n" << proc.log();
    EXPECT_EQ(v.valid_and_fault, 0);
    EXPECT_TRUE(v.healthz_503.has_value()) << "/healthz did not report the stall";
    // Pings every 50 ms while healthy; the stall (1.5 s, flagged after 0.5 s) silences them for about 1 s.
    EXPECT_LT(gaps.max_before, 300.0) << "watchdog pings irregular before the stall";
    EXPECT_GT(gaps.max, 700.0) << "the watchdog kept being pinged while the engine was stalled";
    EXPECT_LT(gaps.max, 2500.0) << "pings did not resume after the stall";
    ASSERT_TRUE(v.valid_after_fault.has_value()) << "no valid result after the stall\n" << proc.log();
    EXPECT_GT(v.valid_reads_after, 5);
    ASSERT_FALSE(pings.empty());
    EXPECT_GT(pings.back(), *v.valid_after_fault - 200ms) << "pings did not come back";
    EXPECT_NE(proc.log().find("engine: stalled"), std::string::npos);
    EXPECT_NE(proc.log().find("engine: running again"), std::string::npos);
    const auto rc = proc.stop(SIGTERM, 10s);
    ASSERT_TRUE(rc.has_value()) << proc.log();
    EXPECT_EQ(*rc, 0) << proc.log();
}
