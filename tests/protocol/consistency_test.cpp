// 16 mock PLCs poll concurrently while the publisher updates at 500 Hz; every
// read is checked for consistency (one measurement per request, no torn values).
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <optional>
#include <random>
#include <thread>

#include "protocol/server.hpp"
#include "test_support.hpp"

using namespace protocol;
using namespace std::chrono_literals;

namespace {

// Float block only (32..54): the sequence copy and the floats must agree.
std::string check_float_block(const std::uint16_t* f, WordOrder order) {
    const std::uint32_t seq = get_u32(f);
    const Measurement m = ptest::make_measurement(seq, {});
    const bool valid = m.found && !m.fault;
    const float g = get_f32(f + (reg::f_groove_offset_mm - reg::float_block), order);
    const float c = get_f32(f + (reg::f_calibration_offset_mm - reg::float_block), order);
    const float conf = get_f32(f + (reg::f_confidence_groove - reg::float_block), order);
    if (conf != static_cast<float>(m.confidence_groove)) return "float confidence";
    if (valid) {
        if (g != static_cast<float>(m.groove_offset_mm)) return "float groove";
        if (c != static_cast<float>(m.calibration_offset_mm)) return "float calibration";
    } else if (!std::isnan(g) || !std::isnan(c)) {
        return "float sentinel";
    }
    return {};
}

// What one client saw; the first problem with its sequence number.
struct ClientResult {
    long reads = 0, torn = 0, errors = 0, backwards = 0;
    std::uint32_t first_seq = 0, last_seq = 0;
    std::string first_problem;

    void note(std::uint32_t seq, const std::string& problem) {
        ++reads;
        if (!problem.empty()) {
            if (torn++ == 0) first_problem = problem + " seq " + std::to_string(seq);
        }
        if (seq < last_seq) ++backwards;
        if (first_seq == 0) first_seq = seq;
        last_seq = seq;
    }
};

// One read of kind 0..3 (3: the float block alone, 1: the whole map with function
// 04, else with 03): "" when it is one consistent measurement, else what is wrong;
// nullopt when the read failed. `seq`: the sequence it read.
std::optional<std::string> read_and_check(ptest::Client& c, int kind, std::uint32_t& seq) {
    std::uint16_t r[125];
    if (kind == 3) {  // float block alone
        if (c.read(reg::float_block, 23, r) != 23) return std::nullopt;
        seq = get_u32(r);
        return check_float_block(r, WordOrder::kCdab);
    }
    const int rc = kind == 1 ? c.read_input(0, reg::count, r) : c.read(0, reg::count, r);
    if (rc != reg::count) return std::nullopt;
    std::string problem = ptest::check_consistent(r, reg::count, WordOrder::kCdab);
    if (problem.empty() && !check_float_block(r + reg::float_block, WordOrder::kCdab).empty())
        problem = "float block of full read";
    if (problem.empty() && get_u32(r + reg::f_sequence) != get_u32(r + reg::sequence)) problem = "two sequences";
    seq = get_u32(r + reg::sequence);
    return problem;
}

// A mock PLC reading kinds drawn from `seed` until `deadline` (at most `max_reads`).
void poll_and_check(std::uint16_t port, unsigned seed, std::chrono::steady_clock::time_point deadline, long max_reads,
                    ClientResult& res) {
    ptest::Client c(port);
    if (!c.connect()) {
        res.errors = 1;
        return;
    }
    std::mt19937 rng(seed);
    for (long n = 0; n < max_reads && std::chrono::steady_clock::now() < deadline; ++n) {
        const int kind = static_cast<int>(rng() % 4);
        std::uint32_t seq = 0;
        const auto problem = read_and_check(c, kind, seq);
        if (!problem) {
            ++res.errors;
            continue;
        }
        res.note(seq, *problem);
    }
}

}  // namespace

TEST(ProtocolConsistency, SixteenClientsAt500HzSeeNoTornReads) {
    ServerConfig cfg;
    cfg.bind_address = "127.0.0.1";
    cfg.port = 0;
    cfg.stale_limit = 60s;  // staleness is tested elsewhere; keep validity a function of the sequence
    cfg.float_word_order = WordOrder::kCdab;
    Server server(cfg);
    server.publish(ptest::make_measurement(1, std::chrono::steady_clock::now()));
    server.start();

    constexpr int kClients = 16;
    constexpr auto kDuration = 2500ms;
    constexpr long kMaxReadsPerClient = 200000;
    std::atomic<bool> stop{false};
    std::atomic<std::uint64_t> published{1};

    std::thread publisher([&] {
        auto next = std::chrono::steady_clock::now();
        for (std::uint64_t seq = 2; !stop.load() && seq < 100000; ++seq) {
            next += 2ms;  // 500 Hz
            std::this_thread::sleep_until(next);
            server.publish(ptest::make_measurement(seq, std::chrono::steady_clock::now()));
            published.store(seq);
        }
    });

    std::vector<ClientResult> results(kClients);
    std::vector<std::thread> clients;
    clients.reserve(kClients);
    const auto deadline = std::chrono::steady_clock::now() + kDuration;
    for (int i = 0; i < kClients; ++i)
        clients.emplace_back(poll_and_check, server.port(), static_cast<unsigned>(i), deadline, kMaxReadsPerClient,
                             std::ref(results[static_cast<std::size_t>(i)]));
    for (auto& t : clients) t.join();
    stop.store(true);
    publisher.join();

    long reads = 0, torn = 0, errors = 0, backwards = 0;
    for (const auto& r : results) {
        reads += r.reads;
        torn += r.torn;
        errors += r.errors;
        backwards += r.backwards;
        if (!r.first_problem.empty()) ADD_FAILURE() << r.first_problem;
    }
    const auto s = server.counters();
    std::printf("[ consistency ] clients=%d reads=%ld torn=%ld errors=%ld published=%llu requests=%llu\n", kClients,
                reads, torn, errors, static_cast<unsigned long long>(published.load()),
                static_cast<unsigned long long>(s.requests_total));
    RecordProperty("reads", std::to_string(reads));
    RecordProperty("torn_reads", std::to_string(torn));
    EXPECT_EQ(torn, 0);
    EXPECT_EQ(errors, 0);
    EXPECT_EQ(backwards, 0);
    EXPECT_GT(reads, kClients);
    EXPECT_GT(published.load(), 10u);
    for (const auto& r : results) EXPECT_GT(r.last_seq, r.first_seq);  // every client saw updates
    server.stop();
}
