// Hostile-input test against the live server: >= 10,000 random and crafted
// frames (bad MBAP length / protocol id, truncated frames, oversize counts,
// function 0x17, byte-at-a-time and slow senders, connect/disconnect storms)
// while a normal client keeps polling. Afterwards a normal client still reads
// correct values and the process has not grown in memory.
#include <gtest/gtest.h>

#include <atomic>
#include <random>
#include <thread>

#include "protocol/server.hpp"
#include "test_support.hpp"
#include "../sanitizer_build.hpp"

using namespace protocol;
using namespace std::chrono_literals;
using Bytes = std::vector<std::uint8_t>;

namespace {

// RSS bounds only without a sanitizer (tests/sanitizer_build.hpp).
using seamtrack::test::kRssMeaningful;

struct Storm {
    std::uint16_t port = 0;
    std::mt19937 rng{4711};
    long frames = 0;        // frames (or frame fragments) sent
    long replies = 0;       // replies received and matched
    long closes = 0;        // connections the server closed on us as expected
    long failures = 0;      // anything unexpected
    std::string first_failure;

    void fail(const std::string& what) {
        if (failures++ == 0) first_failure = what;
    }
    std::uint8_t byte() { return static_cast<std::uint8_t>(rng()); }
    // Whether `s` connected; if not, a failure of `what` ("... connect").
    bool connected(const ptest::RawSocket& s, const std::string& what) {
        if (!s.ok()) fail(what + " connect");
        return s.ok();
    }

    // A well-framed request (valid MBAP) with a crafted or random PDU.
    Bytes crafted_pdu() {
        auto be = [](Bytes& v, unsigned x) {
            v.push_back(static_cast<std::uint8_t>(x >> 8));
            v.push_back(static_cast<std::uint8_t>(x));
        };
        Bytes p;
        switch (rng() % 12) {
            case 0: {  // oversize / zero read counts and addresses
                static const unsigned qty[] = {0, 126, 200, 2000, 65535, 125, 71};
                p.push_back(rng() % 2 ? 0x03 : 0x04);
                be(p, rng() % 3 == 0 ? 65535 : rng() % 100);
                be(p, qty[rng() % 7]);
                break;
            }
            case 1: {  // function 0x17 aimed at the libmodbus 3.1.6 out-of-bounds write
                p = {0x17};
                be(p, 0);
                be(p, 125);
                be(p, 0xFFF0 - rng() % 64);
                const unsigned n = 1 + rng() % 121;
                be(p, n);
                p.push_back(static_cast<std::uint8_t>(2 * n));
                for (unsigned i = 0; i < 2 * n; ++i) p.push_back(byte());
                break;
            }
            case 2: {  // FC16 with inconsistent counts
                p = {0x10};
                be(p, 60 + rng() % 12);
                const unsigned n = rng() % 130;
                be(p, n);
                p.push_back(byte());
                const unsigned data = rng() % 240;
                for (unsigned i = 0; i < data; ++i) p.push_back(byte());
                break;
            }
            case 3: {  // FC06 anywhere, any value
                p = {0x06};
                be(p, rng() % 3 == 0 ? rng() % 65536 : rng() % 80);
                be(p, rng() % 65536);
                break;
            }
            case 4: {  // bit functions with huge counts, mask write, diagnostics, device id
                static const std::uint8_t fcs[] = {0x01, 0x02, 0x05, 0x0F, 0x16, 0x08, 0x2B, 0x11, 0x07, 0x14, 0x15, 0x18};
                p = {fcs[rng() % 12]};
                const unsigned n = rng() % 20;
                for (unsigned i = 0; i < n; ++i) p.push_back(byte());
                break;
            }
            case 5: {  // valid read (must be answered normally)
                p = {0x03};
                be(p, 0);
                be(p, 70);
                break;
            }
            case 6: {  // valid FC16 with in-range values to the PLC heartbeat
                p = {0x10};
                be(p, 69);
                be(p, 1);
                p.push_back(2);
                be(p, rng() % 65536);
                break;
            }
            case 7: {  // known function, truncated PDU
                p = {static_cast<std::uint8_t>(std::array<int, 4>{3, 4, 6, 16}[rng() % 4])};
                const unsigned n = rng() % 4;
                for (unsigned i = 0; i < n; ++i) p.push_back(byte());
                break;
            }
            case 8: {  // maximum-length PDU of a random function
                p.resize(253);
                for (auto& b : p) b = byte();
                break;
            }
            default: {  // fully random PDU
                p.resize(1 + rng() % 40);
                for (auto& b : p) b = byte();
                break;
            }
        }
        return p;
    }

    // Pipelined well-framed requests on one connection, split at random
    // points; every request must get exactly one reply, in order.
    void pipelined(int batches, int per_batch) {
        ptest::RawSocket s(port);
        if (!connected(s, "pipelined")) return;
        std::uint16_t tid = 0;
        for (int b = 0; b < batches; ++b) {
            Bytes stream;
            std::vector<std::uint16_t> tids;
            for (int i = 0; i < per_batch; ++i) {
                const Bytes req = ptest::adu(++tid, byte(), crafted_pdu());
                tids.push_back(tid);
                stream.insert(stream.end(), req.begin(), req.end());
            }
            std::size_t off = 0;
            while (off < stream.size()) {  // random split points across recv boundaries
                const std::size_t n = std::min<std::size_t>(stream.size() - off, 1 + rng() % 700);
                if (!s.send_all(stream.data() + off, n)) return fail("pipelined send");
                off += n;
            }
            frames += per_batch;
            for (int i = 0; i < per_batch; ++i) {
                std::uint8_t h[260];
                if (!s.recv_exact(h, 6)) return fail("pipelined reply header");
                const unsigned len = (h[4] << 8) | h[5];
                if (h[2] != 0 || h[3] != 0 || len < 2 || len > 254) return fail("pipelined reply mbap");
                if (!s.recv_exact(h + 6, len)) return fail("pipelined reply body");
                if (((h[0] << 8) | h[1]) != tids[static_cast<std::size_t>(i)]) return fail("pipelined tid order");
                ++replies;
            }
        }
    }

    // Bad MBAP headers: the server must drop the connection.
    void bad_headers(int n) {
        for (int i = 0; i < n; ++i) {
            ptest::RawSocket s(port);
            if (!connected(s, "bad header")) continue;
            Bytes req = ptest::adu(static_cast<std::uint16_t>(i), 1, ptest::read_pdu(3, 0, 10));
            switch (i % 5) {
                case 0: req[2] = static_cast<std::uint8_t>(1 + rng() % 255); break;  // protocol id != 0
                case 1: req[3] = static_cast<std::uint8_t>(1 + rng() % 255); break;
                case 2: req[4] = 0; req[5] = rng() % 2; break;                       // length 0 / 1
                case 3: req[4] = static_cast<std::uint8_t>(1 + rng() % 255); req[5] = byte(); break;  // > 254
                default:  // random 6 header bytes with a bad protocol id
                    for (int k = 0; k < 6; ++k) req[static_cast<std::size_t>(k)] = byte();
                    req[3] |= 1;
                    break;
            }
            if (!s.send_all(req)) {
                fail("bad header send");
                continue;
            }
            ++frames;
            if (s.closed_by_peer(2000ms)) ++closes;
            else fail("bad header not dropped");
        }
    }

    // Truncated frames: client vanishes mid-frame, or stalls until the byte timeout.
    void truncated(int n) {
        for (int i = 0; i < n; ++i) {
            ptest::RawSocket s(port);
            if (!connected(s, "truncated")) continue;
            const Bytes req = ptest::adu(1, 1, ptest::read_pdu(3, 0, 10));
            const std::size_t cut = 1 + rng() % (req.size() - 1);
            s.send_all(req.data(), cut);
            ++frames;
            if (i % 50 == 0) {  // wait for the byte timeout to drop it
                if (s.closed_by_peer(2000ms)) ++closes;
                else fail("truncated frame not dropped");
            }
        }
    }

    // Connect/disconnect storm: plain closes, RSTs, and a burst above the cap.
    void connect_storm(int n, int burst) {
        for (int i = 0; i < n; ++i) {
            ptest::RawSocket s(port);
            if (!s.ok()) continue;  // backlog full is acceptable
            if (i % 2) {
                linger lg{1, 0};  // RST on close
                ::setsockopt(s.fd, SOL_SOCKET, SO_LINGER, &lg, sizeof lg);
            }
            if (i % 3 == 0) {
                const Bytes req = ptest::adu(1, 1, ptest::read_pdu(3, 0, 70));
                s.send_all(req);
                ++frames;
            }
        }
        std::vector<std::unique_ptr<ptest::RawSocket>> held;
        held.reserve(static_cast<std::size_t>(burst));
        for (int i = 0; i < burst; ++i) held.push_back(std::make_unique<ptest::RawSocket>(port));
        for (auto& h : held) {
            if (!h->ok()) continue;
            const Bytes req = ptest::adu(2, 1, ptest::read_pdu(4, 0, 1));
            h->send_all(req);
            ++frames;
        }
        held.clear();
    }
};

// A valid request sent one byte at a time (gap below the byte timeout) still
// gets its reply; a sender slower than the byte timeout gets dropped.
void slow_senders(std::uint16_t port, int requests, std::atomic<long>& frames, std::atomic<long>& ok,
                  std::atomic<long>& dropped) {
    {
        ptest::RawSocket s(port);
        for (int i = 0; s.ok() && i < requests; ++i) {
            const Bytes req = ptest::adu(static_cast<std::uint16_t>(i), 1, ptest::read_pdu(3, 0, 70));
            for (auto b : req) {
                s.send_all(&b, 1);
                std::this_thread::sleep_for(1ms);
            }
            ++frames;
            std::uint8_t rsp[9 + 140];
            if (s.recv_exact(rsp, sizeof rsp) && rsp[7] == 0x03) ++ok;
        }
    }
    for (int i = 0; i < 3; ++i) {
        ptest::RawSocket s(port);
        const Bytes req = ptest::adu(1, 1, ptest::read_pdu(3, 0, 1));
        bool closed = false;
        for (std::size_t k = 0; k < req.size() && !closed; ++k) {
            if (!s.send_all(&req[k], 1)) closed = true;
            else closed = s.closed_by_peer(600ms);  // > 150 ms byte timeout
        }
        ++frames;
        if (closed) ++dropped;
    }
}

// Registers that change with time or with what the storm writes: not compared
// before and after.
bool time_dependent(int a) {
    return a == reg::heartbeat || a == reg::age_ms || a == reg::f_age_ms || a == reg::f_age_ms + 1 ||
           a == reg::plc_heartbeat_echo || a == reg::cmd_plc_heartbeat || a == reg::command_counter ||
           a == reg::last_command_error || a == reg::cmd_enable || a == reg::status || a == reg::cmd_travel_speed ||
           a == reg::cmd_expected_spacing;
}

// A normal PLC polling every 2 ms on a thread of its own until stop() (or the
// destructor): a read counts as ok when it shows measurement 778 with `expected`'s offset.
class PollingPlc {
public:
    PollingPlc(std::uint16_t port, const RegisterImage& expected)
        : thread_([this, port, groove = get_i32(expected.data() + reg::groove_offset_um)] { poll(port, groove); }) {}
    ~PollingPlc() { stop(); }
    PollingPlc(const PollingPlc&) = delete;
    PollingPlc& operator=(const PollingPlc&) = delete;
    void stop() {
        stop_.store(true);
        if (thread_.joinable()) thread_.join();
    }
    long ok() const { return ok_.load(); }
    long bad() const { return bad_.load(); }

private:
    void poll(std::uint16_t port, std::int32_t groove_um) {
        ptest::Client c(port);
        if (!c.connect()) {
            ++bad_;
            return;
        }
        std::uint16_t r[reg::count];
        for (long i = 0; i < 1'000'000 && !stop_.load(); ++i) {
            const bool answered = c.read(0, reg::count, r) == reg::count;
            if (answered && get_u32(r + reg::sequence) == 778 && get_i32(r + reg::groove_offset_um) == groove_um)
                ++ok_;
            else
                ++bad_;
            std::this_thread::sleep_for(2ms);
        }
    }

    std::atomic<bool> stop_{false};
    std::atomic<long> ok_{0}, bad_{0};
    std::thread thread_;  // last: starts once the counters exist
};

// The server's configuration for the storm: staleness off, byte and frame timeouts widened.
ServerConfig hostile_input_config() {
    ServerConfig cfg;
    cfg.bind_address = "127.0.0.1";
    cfg.port = 0;
    cfg.stale_limit = 3600s;
    // Wider than the 50 ms default so a byte-at-a-time sender descheduled on a
    // loaded CI machine is not mistaken for a stalled one.
    cfg.timeouts.byte_timeout = 150ms;
    cfg.timeouts.frame_timeout = 2s;
    return cfg;
}

// The whole map in one read by a fresh client.
void read_image(std::uint16_t port, RegisterImage& image) {
    ptest::Client c(port);
    ASSERT_TRUE(c.connect());
    ASSERT_EQ(c.read(0, reg::count, image.data()), reg::count);
}

// Every kind of abuse once, so allocator pools and thread stacks exist.
void warm_up(Storm& storm) {
    storm.pipelined(20, 50);
    storm.bad_headers(100);
    storm.truncated(50);
    storm.connect_storm(100, 40);
}

// The real run (>= 10,000 frames); the slow senders on a thread of their own.
void storm_the_server(Storm& storm, std::atomic<long>& slow_frames, std::atomic<long>& slow_ok,
                      std::atomic<long>& slow_dropped) {
    std::thread slow([&, port = storm.port] { slow_senders(port, 20, slow_frames, slow_ok, slow_dropped); });
    storm.pipelined(200, 50);
    storm.bad_headers(1500);
    storm.truncated(500);
    storm.connect_storm(600, 40);
    storm.pipelined(20, 50);
    slow.join();
}

}  // namespace

TEST(ProtocolMalformedInput, HostileClientsNeverStallOrGrowTheServer) {
    Server server(hostile_input_config());
    server.start();
    server.publish(ptest::make_measurement(778, std::chrono::steady_clock::now()));

    RegisterImage expected{};
    ASSERT_NO_FATAL_FAILURE(read_image(server.port(), expected));
    PollingPlc poller(server.port(), expected);  // the whole time

    Storm storm;
    storm.port = server.port();
    std::atomic<long> slow_frames{0}, slow_ok{0}, slow_dropped{0};
    warm_up(storm);
    ASSERT_TRUE(ptest::wait_until([&] { return server.counters().connections_open <= 2; }, 5000ms));
    const long rss_before = ptest::rss_kb();
    const long frames_warmup = storm.frames;

    storm_the_server(storm, slow_frames, slow_ok, slow_dropped);
    ASSERT_TRUE(ptest::wait_until([&] { return server.counters().connections_open <= 1; }, 5000ms));
    const long rss_after = ptest::rss_kb();
    poller.stop();

    const long frames = storm.frames - frames_warmup + slow_frames.load();
    const auto s = server.counters();
    std::printf(
        "[ malformed ] frames=%ld (warm-up %ld) replies=%ld closes=%ld slow_ok=%ld slow_dropped=%ld "
        "poll_ok=%ld poll_bad=%ld rss_before=%ldkB rss_after=%ldkB growth=%ldkB malformed_closed=%llu "
        "refused=%llu timeouts=%llu\n",
        frames, frames_warmup, storm.replies, storm.closes, slow_ok.load(), slow_dropped.load(), poller.ok(),
        poller.bad(), rss_before, rss_after, rss_after - rss_before,
        static_cast<unsigned long long>(s.connections_closed_malformed),
        static_cast<unsigned long long>(s.connections_refused),
        static_cast<unsigned long long>(s.connections_closed_timeout));
    RecordProperty("frames", std::to_string(frames));
    RecordProperty("rss_growth_kb", std::to_string(rss_after - rss_before));

    EXPECT_EQ(storm.failures, 0) << storm.first_failure;
    EXPECT_GE(frames, 10000);
    EXPECT_EQ(slow_ok.load(), 20);
    EXPECT_EQ(slow_dropped.load(), 3);
    EXPECT_EQ(poller.bad(), 0);
    EXPECT_GT(poller.ok(), 0);
    if (kRssMeaningful) {
        EXPECT_LT(rss_after - rss_before, 2048);
    }
    EXPECT_GT(s.connections_closed_malformed, 1000u);
    EXPECT_TRUE(server.running());

    // A normal client afterwards reads correct values.
    ptest::Client c(server.port());
    ASSERT_TRUE(c.connect());
    std::uint16_t r[reg::count]{};
    ASSERT_EQ(c.read(0, reg::count, r), reg::count);
    for (int a = 0; a < reg::count; ++a) {
        if (!time_dependent(a)) {
            EXPECT_EQ(r[a], expected[static_cast<std::size_t>(a)]) << a;
        }
    }
    EXPECT_TRUE(r[reg::status] & status_bit::valid);
    server.stop();
}
