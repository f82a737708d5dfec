// Counters of the Modbus server for the metrics endpoint. Updated by the
// server thread, read from any thread via snapshot().
#pragma once

#include <array>
#include <atomic>
#include <cstdint>

namespace protocol {

struct CountersSnapshot {
    std::array<std::uint64_t, 256> requests_by_function{};  // complete, well-framed requests
    std::uint64_t requests_total = 0;
    std::array<std::uint64_t, 16> exceptions_by_code{};     // index = exception code (1..4 used)
    std::uint64_t exceptions_total = 0;
    std::uint64_t connections_accepted = 0;
    std::uint64_t connections_open = 0;          // gauge
    std::uint64_t connections_refused = 0;       // allow-list or connection cap
    std::uint64_t connections_evicted = 0;       // oldest idle dropped for a newcomer
    std::uint64_t connections_closed_idle = 0;   // idle timeout
    std::uint64_t connections_closed_timeout = 0;  // byte/frame timeout in a partial frame
    std::uint64_t connections_closed_malformed = 0;  // bad MBAP header
    std::uint64_t connections_closed_peer = 0;   // peer closed / socket error / not reading
    std::uint64_t frames_malformed = 0;
    std::uint64_t bytes_received = 0;
    std::uint64_t bytes_sent = 0;
    std::uint64_t commands_accepted = 0;         // write requests (06/16) accepted
    std::uint64_t commands_rejected = 0;         // write requests refused
};

class Counters {
public:
    using A = std::atomic<std::uint64_t>;
    std::array<A, 256> requests_by_function{};
    A requests_total{0};
    std::array<A, 16> exceptions_by_code{};
    A exceptions_total{0};
    A connections_accepted{0};
    A connections_open{0};
    A connections_refused{0};
    A connections_evicted{0};
    A connections_closed_idle{0};
    A connections_closed_timeout{0};
    A connections_closed_malformed{0};
    A connections_closed_peer{0};
    A frames_malformed{0};
    A bytes_received{0};
    A bytes_sent{0};
    A commands_accepted{0};
    A commands_rejected{0};

    static void inc(A& a, std::uint64_t n = 1) { a.fetch_add(n, std::memory_order_relaxed); }
    static void dec(A& a) { a.fetch_sub(1, std::memory_order_relaxed); }

    [[nodiscard]] CountersSnapshot snapshot() const {
        CountersSnapshot s;
        auto ld = [](const A& a) { return a.load(std::memory_order_relaxed); };
        for (std::size_t i = 0; i < requests_by_function.size(); ++i)
            s.requests_by_function[i] = ld(requests_by_function[i]);
        for (std::size_t i = 0; i < exceptions_by_code.size(); ++i)
            s.exceptions_by_code[i] = ld(exceptions_by_code[i]);
        s.requests_total = ld(requests_total);
        s.exceptions_total = ld(exceptions_total);
        s.connections_accepted = ld(connections_accepted);
        s.connections_open = ld(connections_open);
        s.connections_refused = ld(connections_refused);
        s.connections_evicted = ld(connections_evicted);
        s.connections_closed_idle = ld(connections_closed_idle);
        s.connections_closed_timeout = ld(connections_closed_timeout);
        s.connections_closed_malformed = ld(connections_closed_malformed);
        s.connections_closed_peer = ld(connections_closed_peer);
        s.frames_malformed = ld(frames_malformed);
        s.bytes_received = ld(bytes_received);
        s.bytes_sent = ld(bytes_sent);
        s.commands_accepted = ld(commands_accepted);
        s.commands_rejected = ld(commands_rejected);
        return s;
    }
};

}  // namespace protocol
