// Throughput / latency of the Modbus TCP server on loopback.
//   build-proto/bin/modbus_bench --benchmark_min_time=3
// BM_Read40/threads:N : N libmodbus clients (one per thread), each reading 40
// holding registers (0..39) back to back while a publisher updates at 500 Hz.
// items_per_second = requests/s of all clients together; p50_us / p99_us =
// round-trip percentiles (mean over threads of each thread's percentile); at the
// end the RTTs of all threads of the last run are pooled and printed.
#include <benchmark/benchmark.h>
#include <modbus/modbus.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <map>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include "protocol/request_handler.hpp"
#include "protocol/server.hpp"

namespace {

using Clock = std::chrono::steady_clock;

std::unique_ptr<protocol::Server> g_server;
std::mutex g_pool_mutex;
std::map<int, std::vector<double>> g_pool;  // threads -> RTTs of the last run, all threads pooled

protocol::Measurement sample(std::uint64_t seq) {
    protocol::Measurement m;
    m.sequence = seq;
    m.frame_id = static_cast<std::uint32_t>(seq);
    m.capture_time = Clock::now();
    m.found = true;
    m.mode = protocol::Mode::kTracking;
    m.groove_offset_mm = 1.0 + static_cast<double>(seq % 100) * 0.01;
    m.calibration_offset_mm = 20.0;
    m.spacing_mm = 19.0;
    m.confidence_groove = 0.9;
    m.confidence_calibration = 0.9;
    m.fps = 500;
    m.camera_connected = true;
    return m;
}

double percentile(std::vector<double>& v, double p) {
    if (v.empty()) return 0.0;
    const auto k = static_cast<std::size_t>(p * static_cast<double>(v.size() - 1));
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
    return v[k];
}

void BM_Read40(benchmark::State& state) {
    modbus_t* ctx = modbus_new_tcp("127.0.0.1", g_server->port());
    modbus_set_response_timeout(ctx, 2, 0);
    if (modbus_connect(ctx) != 0) {
        state.SkipWithError("connect failed");
        modbus_free(ctx);
        return;
    }
    std::vector<double> rtt_us;
    rtt_us.reserve(1 << 20);
    std::uint16_t regs[40];
    long errors = 0;
    if (state.thread_index() == 0) {
        std::lock_guard l(g_pool_mutex);
        g_pool[state.threads()].clear();
    }
    for (auto _ : state) {
        const auto t0 = Clock::now();
        if (modbus_read_registers(ctx, 0, 40, regs) != 40) ++errors;
        const auto t1 = Clock::now();
        if (rtt_us.size() < rtt_us.capacity())
            rtt_us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
        benchmark::DoNotOptimize(regs);
    }
    state.SetItemsProcessed(state.iterations());
    {
        std::lock_guard l(g_pool_mutex);
        auto& pool = g_pool[state.threads()];
        pool.insert(pool.end(), rtt_us.begin(), rtt_us.end());
    }
    state.counters["p50_us"] = benchmark::Counter(percentile(rtt_us, 0.50), benchmark::Counter::kAvgThreads);
    const double p99 = percentile(rtt_us, 0.99);
    state.counters["p99_us"] = benchmark::Counter(p99, benchmark::Counter::kAvgThreads);
    state.counters["errors"] = benchmark::Counter(static_cast<double>(errors));
    modbus_close(ctx);
    modbus_free(ctx);
}
BENCHMARK(BM_Read40)->Threads(1)->Threads(16)->UseRealTime();

// The request handling alone (framing, encode of the whole image, libmodbus reply), no network.
void BM_HandleRead40(benchmark::State& state) {
    protocol::Counters counters;
    protocol::RequestHandler handler(protocol::HandlerConfig{}, counters);
    const std::optional<protocol::Measurement> latest = sample(1);
    const std::vector<std::uint8_t> req{0, 1, 0, 0, 0, 6, 1, 3, 0, 0, 0, 40};
    std::vector<std::uint8_t> out;
    out.reserve(256);
    for (auto _ : state) {
        out.clear();
        handler.handle(req, latest, Clock::now(), out);
        benchmark::DoNotOptimize(out.data());
    }
    state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_HandleRead40);

}  // namespace

int main(int argc, char** argv) {
    benchmark::Initialize(&argc, argv);
    protocol::ServerConfig cfg;
    cfg.bind_address = "127.0.0.1";
    cfg.port = 0;
    g_server = std::make_unique<protocol::Server>(cfg);
    g_server->start();
    std::atomic<bool> stop{false};
    std::thread publisher([&] {
        auto next = Clock::now();
        for (std::uint64_t seq = 1; !stop.load(); ++seq) {
            next += std::chrono::milliseconds(2);  // 500 Hz
            std::this_thread::sleep_until(next);
            g_server->publish(sample(seq));
        }
    });
    benchmark::RunSpecifiedBenchmarks();
    stop.store(true);
    for (auto& [threads, v] : g_pool) {
        if (v.empty()) continue;
        const double p50 = percentile(v, 0.50), p99 = percentile(v, 0.99), p999 = percentile(v, 0.999);
        std::printf("pooled RTT, 40-register read, %2d client(s): n=%zu p50=%.1f us p99=%.1f us p99.9=%.1f us\n",
                    threads, v.size(), p50, p99, p999);
    }
    publisher.join();
    const auto c = g_server->counters();
    std::printf("server: requests=%llu exceptions=%llu connections_accepted=%llu refused=%llu\n",
                static_cast<unsigned long long>(c.requests_total), static_cast<unsigned long long>(c.exceptions_total),
                static_cast<unsigned long long>(c.connections_accepted),
                static_cast<unsigned long long>(c.connections_refused));
    g_server->stop();
    benchmark::Shutdown();
    return 0;
}
