// Helpers shared by the protocol tests: deterministic measurements, raw
// sockets with bounded waits, RSS; the libmodbus client (mock PLC) and
// wait_until are the shared ones of tests/support/.
#pragma once

#include <arpa/inet.h>
#include <modbus/modbus.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <functional>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "protocol/commands.hpp"
#include "protocol/measurement.hpp"
#include "protocol/register_map.hpp"
#include "tests/support/loopback.hpp"
#include "tests/support/modbus_client.hpp"
#include "tests/support/wait_until.hpp"

namespace ptest {

using namespace std::chrono_literals;

// Every field is a function of the sequence, so a reader can check that all
// values of one read belong to the same measurement.
inline protocol::Measurement make_measurement(std::uint64_t seq, protocol::SteadyTime capture) {
    protocol::Measurement m;
    m.sequence = seq;
    m.frame_id = static_cast<std::uint32_t>(seq * 3 + 1);
    m.capture_time = capture;
    m.found = (seq % 7) != 0;
    m.mode = static_cast<protocol::Mode>(seq % 3);
    const double k = static_cast<double>(seq % 100000);
    m.groove_offset_mm = -50.0 + k * 0.001;        // exact in um
    m.calibration_offset_mm = 20.0 + k * 0.002;
    m.spacing_mm = m.calibration_offset_mm - m.groove_offset_mm;
    m.heading_deg = static_cast<double>(seq % 3000) * 0.01 - 15.0;
    m.curvature_per_m = static_cast<double>(seq % 1000) * 1e-6;
    m.confidence_groove = static_cast<double>(seq % 10001) / 10000.0;
    m.confidence_calibration = static_cast<double>((seq * 7) % 10001) / 10000.0;
    m.fps = 100.0 + static_cast<double>(seq % 50);
    m.latency_ms = 1.0 + static_cast<double>(seq % 20) * 0.1;
    m.camera_connected = true;
    m.fault = (seq % 11) == 0;
    return m;
}

// Checks a read of registers [0, n) against make_measurement(seq). Returns an
// empty string if consistent, else a description.
inline std::string check_consistent(const std::uint16_t* r, int n, protocol::WordOrder order) {
    using namespace protocol;
    if (n < 54) return "short read";
    const std::uint32_t seq = get_u32(r + reg::sequence);
    const Measurement m = make_measurement(seq, {});
    const bool valid_expected = m.found && !m.fault;  // camera connected, staleness disabled by test
    const std::uint16_t st = r[reg::status];
    if (((st & status_bit::valid) != 0) != valid_expected) return "valid bit";
    if (((st & status_bit::fault) != 0) != m.fault) return "fault bit";
    if (((st & status_bit::found) != 0) != m.found) return "found bit";
    if (r[reg::mode] != static_cast<std::uint16_t>(m.mode)) return "mode";
    if (get_u32(r + reg::frame_id) != m.frame_id) return "frame id";
    if (get_u32(r + reg::f_sequence) != seq) return "float block sequence";
    if (r[reg::confidence_groove] != scale_u16(m.confidence_groove, 10000.0)) return "confidence";
    if (r[reg::fps_x100] != scale_u16(m.fps, 100.0)) return "fps";
    const std::int32_t g = get_i32(r + reg::groove_offset_um);
    const std::int32_t c = get_i32(r + reg::calibration_offset_um);
    if (valid_expected) {
        if (g != scale_i32(m.groove_offset_mm, 1000.0)) return "groove offset";
        if (c != scale_i32(m.calibration_offset_mm, 1000.0)) return "calibration offset";
        if (get_i32(r + reg::spacing_um) != scale_i32(m.spacing_mm, 1000.0)) return "spacing";
        if (get_f32(r + reg::f_groove_offset_mm, order) != static_cast<float>(m.groove_offset_mm))
            return "float groove";
    } else {
        if (g != kInvalidI32 || c != kInvalidI32) return "sentinel";
    }
    return {};
}

// Whether the PLC's commands as the handler or server holds them are `want`, field
// by field (not plc_heartbeat_changed, a time); the failure names every field that differs.
inline ::testing::AssertionResult same_commands(const protocol::CommandState& got, const protocol::CommandState& want) {
    std::string diff;
    const auto field = [&](const char* name, auto g, auto w) {
        if (g != w) diff += std::string(" ") + name + " " + std::to_string(g) + " (want " + std::to_string(w) + ")";
    };
    field("enable", got.enable, want.enable);
    field("travel_speed_mm_s", got.travel_speed_mm_s, want.travel_speed_mm_s);
    field("expected_spacing_x100", got.expected_spacing_x100, want.expected_spacing_x100);
    field("plc_heartbeat", got.plc_heartbeat, want.plc_heartbeat);
    field("job", got.job, want.job);
    field("redetect_requests", got.redetect_requests, want.redetect_requests);
    field("reset_requests", got.reset_requests, want.reset_requests);
    if (diff.empty()) return ::testing::AssertionSuccess();
    return ::testing::AssertionFailure() << "command state differs:" << diff;
}

// The mock PLC (tests/support/modbus_client.hpp): 2 s response timeout.
using Client = seamtrack::test::ModbusClient;

inline int exception_of_last_error() {
    return (errno > MODBUS_ENOBASE && errno < MODBUS_ENOBASE + 16) ? errno - MODBUS_ENOBASE : -1;
}

// Raw TCP socket to the server (for hostile clients).
struct RawSocket {
    int fd = -1;
    explicit RawSocket(std::uint16_t port) {
        fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
        if (!seamtrack::test::connect_loopback(fd, port)) {
            ::close(fd);
            fd = -1;
        } else {
            const int one = 1;
            ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
        }
    }
    ~RawSocket() { close(); }
    RawSocket(const RawSocket&) = delete;
    RawSocket& operator=(const RawSocket&) = delete;
    void close() {
        if (fd >= 0) ::close(fd);
        fd = -1;
    }
    [[nodiscard]] bool ok() const { return fd >= 0; }
    bool send_all(const std::uint8_t* p, std::size_t n) {
        while (n > 0) {
            const ssize_t k = ::send(fd, p, n, MSG_NOSIGNAL);
            if (k <= 0) return false;
            p += k;
            n -= static_cast<std::size_t>(k);
        }
        return true;
    }
    bool send_all(const std::vector<std::uint8_t>& v) { return send_all(v.data(), v.size()); }
    // Reads exactly n bytes within timeout; false on EOF/error/timeout.
    bool recv_exact(std::uint8_t* p, std::size_t n, std::chrono::milliseconds timeout = 2000ms) {
        const auto deadline = std::chrono::steady_clock::now() + timeout;
        while (n > 0) {
            const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
                deadline - std::chrono::steady_clock::now());
            if (left.count() <= 0) return false;
            pollfd pf{fd, POLLIN, 0};
            if (::poll(&pf, 1, static_cast<int>(left.count())) <= 0) return false;
            const ssize_t k = ::recv(fd, p, n, 0);
            if (k <= 0) return false;
            p += k;
            n -= static_cast<std::size_t>(k);
        }
        return true;
    }
    // True if the peer closed the connection within timeout.
    bool closed_by_peer(std::chrono::milliseconds timeout = 2000ms) {
        const auto deadline = std::chrono::steady_clock::now() + timeout;
        std::uint8_t b[512];
        while (std::chrono::steady_clock::now() < deadline) {
            pollfd pf{fd, POLLIN, 0};
            if (::poll(&pf, 1, 20) < 0) return false;
            if (pf.revents & (POLLIN | POLLHUP | POLLERR)) {
                const ssize_t k = ::recv(fd, b, sizeof b, MSG_DONTWAIT);
                if (k == 0) return true;
                if (k < 0 && errno != EAGAIN && errno != EWOULDBLOCK) return true;
            }
        }
        return false;
    }
};

inline std::vector<std::uint8_t> adu(std::uint16_t tid, std::uint8_t unit, const std::vector<std::uint8_t>& pdu) {
    std::vector<std::uint8_t> v(7 + pdu.size());
    v[0] = static_cast<std::uint8_t>(tid >> 8);
    v[1] = static_cast<std::uint8_t>(tid);
    v[4] = static_cast<std::uint8_t>((pdu.size() + 1) >> 8);
    v[5] = static_cast<std::uint8_t>(pdu.size() + 1);
    v[6] = unit;
    for (std::size_t i = 0; i < pdu.size(); ++i) v[7 + i] = pdu[i];
    return v;
}

inline std::vector<std::uint8_t> read_pdu(std::uint8_t fc, std::uint16_t addr, std::uint16_t qty) {
    return {fc, static_cast<std::uint8_t>(addr >> 8), static_cast<std::uint8_t>(addr),
            static_cast<std::uint8_t>(qty >> 8), static_cast<std::uint8_t>(qty)};
}

using seamtrack::test::wait_until;  // tests/support/wait_until.hpp

inline long rss_kb() {
    std::ifstream f("/proc/self/status");
    std::string line;
    while (std::getline(f, line))
        if (line.rfind("VmRSS:", 0) == 0) return std::stol(line.substr(6));
    return -1;
}

}  // namespace ptest
