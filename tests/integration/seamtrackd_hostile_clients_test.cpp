// seamtrackd with hostile network peers on both of its ports while a PLC polls:
// Modbus clients that connect and never send (more than the connection cap),
// that send a request one byte at a time, that flood requests without reading
// the replies; HTTP clients that trickle a header (slowloris, more than the
// connection cap) or send oversize requests. The PLC's every read must be
// answered, its results stay valid and fresh, the server heartbeat must not
// stall for more than 100 ms, and afterwards the service is healthy and exits 0.
#include <gtest/gtest.h>

#include <atomic>
#include <csignal>

#include "daemon_test_support.hpp"

using namespace seamtrack::test;
namespace reg = protocol::reg;
namespace sb = protocol::status_bit;

namespace {

// A loopback TCP socket, closed on destruction; -1 when the connect failed.
struct Socket {
    int fd = -1;
    explicit Socket(std::uint16_t port) {
        fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
        timeval tv{0, 200000};
        ::setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof tv);
        if (!connect_loopback(fd, port)) {
            ::close(fd);
            fd = -1;
        }
    }
    ~Socket() {
        if (fd >= 0) ::close(fd);
    }
    Socket(const Socket&) = delete;
    Socket& operator=(const Socket&) = delete;
    bool send_bytes(const void* p, std::size_t n) const {
        return fd >= 0 && ::send(fd, p, n, MSG_NOSIGNAL | MSG_DONTWAIT) == static_cast<ssize_t>(n);
    }
};

// Read holding registers 0..69, transaction id t.
std::vector<std::uint8_t> read_request(std::uint16_t t) {
    return {static_cast<std::uint8_t>(t >> 8), static_cast<std::uint8_t>(t), 0, 0, 0, 6, 1, 3, 0, 0, 0, 70};
}

// The hostile peers, each on a thread of its own from the constructor on, until
// the destructor (or stop()) ends and joins them all.
class Attack {
public:
    Attack(std::uint16_t modbus_port, std::uint16_t http_port) {
        silent_modbus(modbus_port);
        for (int k = 0; k < 3; ++k) slow_modbus(modbus_port, static_cast<std::uint16_t>(k));
        for (int k = 0; k < 2; ++k) flooding_modbus(modbus_port);
        slowloris_http(http_port);
        oversize_http(http_port);
    }
    ~Attack() { stop(); }
    Attack(const Attack&) = delete;
    Attack& operator=(const Attack&) = delete;

    void stop() {
        stop_ = true;
        for (auto& t : attackers_)
            if (t.joinable()) t.join();
    }
    long flood_frames() const { return flood_frames_.load(); }

private:
    // Modbus: 24 connections that never send (the cap is 16), held open throughout.
    void silent_modbus(std::uint16_t port) {
        attackers_.emplace_back([this, port] {
            std::vector<std::unique_ptr<Socket>> silent;
            while (silent.size() < 24) silent.push_back(std::make_unique<Socket>(port));
            while (!stop_) std::this_thread::sleep_for(20ms);
        });
    }
    // Modbus: a client sending a request one byte every 30 ms.
    void slow_modbus(std::uint16_t port, std::uint16_t tid) {
        attackers_.emplace_back([this, port, tid] {
            while (!stop_) {
                Socket s(port);
                const auto req = read_request(tid);
                for (std::size_t i = 0; i < req.size() && !stop_; ++i) {
                    if (!s.send_bytes(&req[i], 1)) break;
                    std::this_thread::sleep_for(30ms);
                }
            }
        });
    }
    // Modbus: a client flooding requests in bursts of 200 (about 100,000 a second
    // when the server keeps up) and never reading a reply.
    void flooding_modbus(std::uint16_t port) {
        attackers_.emplace_back([this, port] {
            while (!stop_) {
                Socket s(port);
                bool open = true;
                for (std::uint16_t t = 0; !stop_ && open; ++t) {
                    const auto req = read_request(t);
                    if (s.send_bytes(req.data(), req.size())) {
                        ++flood_frames_;
                    } else if (errno != EAGAIN && errno != EWOULDBLOCK) {
                        open = false;  // dropped by the server: connect again
                    }
                    if (t % 200 == 0) std::this_thread::sleep_for(2ms);
                }
            }
        });
    }
    // HTTP: 40 slowloris connections (the cap is 32), one header byte every 100 ms.
    void slowloris_http(std::uint16_t port) {
        attackers_.emplace_back([this, port] {
            std::vector<std::unique_ptr<Socket>> slow;
            slow.reserve(40);
            for (int i = 0; i < 40; ++i) slow.push_back(std::make_unique<Socket>(port));
            const std::string head = "GET /status HTTP/1.1\r\nHost: x\r\nX-Slow: ";
            for (std::size_t i = 0; !stop_; ++i) {
                for (auto& s : slow) {
                    const char c = i < head.size() ? head[i] : 'a';
                    if (!s->send_bytes(&c, 1)) s = std::make_unique<Socket>(port);
                }
                std::this_thread::sleep_for(100ms);
            }
        });
    }
    // HTTP: oversize requests (64 KiB of header).
    void oversize_http(std::uint16_t port) {
        attackers_.emplace_back([this, port] {
            const std::string big = "GET / HTTP/1.1\r\nHost: x\r\nX-Big: " + std::string(65536, 'b') + "\r\n\r\n";
            while (!stop_) {
                Socket s(port);
                s.send_bytes(big.data(), big.size());
                std::this_thread::sleep_for(50ms);
            }
        });
    }

    std::atomic<bool> stop_{false};
    std::atomic<long> flood_frames_{0};
    std::vector<std::thread> attackers_;
};

// What the PLC saw polling every 10 ms.
struct PlcPoll {
    int reads = 0, failed = 0, valid = 0, stale_valid = 0;
    double max_gap_ms = 0;  // longest time the server heartbeat (reg 6) stood still
};

PlcPoll poll(MockPlc& plc, std::chrono::milliseconds duration) {
    PlcPoll p;
    std::optional<std::uint16_t> hb;
    auto hb_changed = std::chrono::steady_clock::now();
    const auto end = std::chrono::steady_clock::now() + duration;
    while (std::chrono::steady_clock::now() < end) {
        const auto r = plc.read_all();
        const auto now = std::chrono::steady_clock::now();
        ++p.reads;
        if (!r) {
            ++p.failed;
            plc.connect();
        } else {
            if (bit(*r, sb::valid)) {
                ++p.valid;
                if ((*r)[reg::age_ms] > (*r)[reg::stale_limit_ms]) ++p.stale_valid;
            }
            const std::uint16_t h = (*r)[reg::heartbeat];
            if (!hb || h != *hb) {
                if (hb)
                    p.max_gap_ms =
                        std::max(p.max_gap_ms, std::chrono::duration<double, std::milli>(now - hb_changed).count());
                hb = h;
                hb_changed = now;
            }
        }
        std::this_thread::sleep_for(10ms);
    }
    return p;
}

}  // namespace

TEST(SeamtrackdHostileClients, SilentSlowAndFloodingPeersDoNotDisturbThePlc) {
    Daemon d("hostile", kStillSceneYaml);
    MockPlc plc(d.modbus_port);
    ASSERT_NO_FATAL_FAILURE(wait_valid_result(d, plc));

    Attack attack(d.modbus_port, d.http_port);
    const PlcPoll p = poll(plc, 4s);  // under attack
    const bool alive_during = d.proc.running();
    const auto healthz = seamtrack::test::http::fetch(d.http_port, "/healthz");
    attack.stop();

    std::printf("hostile: reads=%d failed=%d valid=%d stale_valid=%d max_heartbeat_gap_ms=%.1f flood_frames=%ld\n",
                p.reads, p.failed, p.valid, p.stale_valid, p.max_gap_ms, attack.flood_frames());
    EXPECT_TRUE(alive_during) << d.proc.log();
    EXPECT_EQ(p.failed, 0) << "the PLC's reads must all be answered";
    EXPECT_EQ(p.stale_valid, 0);
    if (kTimingMeaningful) {  // speed bounds: release builds (TSan: 166 reads, 94 ms gap)
        EXPECT_GT(p.valid, p.reads * 9 / 10);
        EXPECT_LE(p.max_gap_ms, 100.0);
        EXPECT_GT(p.reads, 200);
    } else {
        // Under a sanitizer on a busy machine the engine falls behind the stale
        // limit now and then (TSan with two CPU hogs: 77 of 90 valid).
        EXPECT_GT(p.valid, p.reads / 2);
        EXPECT_GT(p.reads, 50);
    }
    // More slow connections than the HTTP cap: a new client is answered at once,
    // "200 ok" (a slow one made room) or, when the attacker's reconnects took
    // every slot within the last second, "503 too many connections"
    // (docs/operations.md); never left hanging.
    ASSERT_TRUE(healthz.has_value()) << "HTTP did not answer while under attack";
    EXPECT_TRUE(healthz->status == 200 || (healthz->status == 503 && healthz->body.find("too many") != std::string::npos))
        << healthz->status << " " << healthz->body;
    std::printf("hostile: /healthz during the attack: %d\n", healthz->status);

    // Afterwards: healthy within the request deadline of the slow connections, and a clean exit.
    ASSERT_TRUE(wait_for([&] { auto h = seamtrack::test::http::fetch(d.http_port, "/healthz"); return h && h->status == 200; },
                         7s, 50ms));
    const auto rc = d.proc.stop(SIGTERM, 10s);
    ASSERT_TRUE(rc.has_value()) << d.proc.log();
    EXPECT_EQ(*rc, 0) << d.proc.log();
}
