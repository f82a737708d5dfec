// libFuzzer target: a Modbus TCP connection's byte stream as the server
// receives it, in arbitrary pieces, without sockets.
//
// Server::service_input() (protocol/server.cpp) appends each recv() to the
// connection's buffer, splits complete ADUs off the front with split_frames()
// (protocol/request_handler.hpp), hands each to RequestHandler::handle(), drops
// the connection on bad framing and keeps the incomplete tail for the next
// recv(). This target calls that same split_frames() with piece sizes chosen
// by the input and checks that framing does not depend on how TCP cut the
// stream: the replies, the drop decision, the
// leftover bytes and the command state equal those of the same stream
// delivered in one piece; every reply is well formed (fuzz_modbus_support.hpp).
// The published measurement is also chosen by the input (NaN, inf, huge,
// negative values reach encode_image()).
//
// Input: byte 0 = flags (bit 0: a measurement is published, bit 1: float word
// order CDAB, bits 3..7: seed of the piece sizes, 0 = one piece); when bit 0 is
// set, 13 bytes of measurement follow (mode, flags, age ms (2), 9 value
// selectors); the rest is the stream.
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>
#include <span>
#include <vector>

#include "protocol/request_handler.hpp"
#include "tests/fuzz/fuzz_modbus_support.hpp"

namespace {

using namespace protocol;

const SteadyTime kNow = SteadyTime{} + std::chrono::hours(1);

double value_from(std::uint8_t b) {
    constexpr double kInf = std::numeric_limits<double>::infinity();
    static const double special[16] = {0.0,     -0.0,        std::numeric_limits<double>::quiet_NaN(),
                                       kInf,    -kInf,       1e300,
                                       -1e300,  5e-324,      2147483.647,
                                       -2147483.648, 2147483.6485, 1e-9,
                                       65535.5, 4294967296.0, 0.99999,
                                       1.00001};
    if (b >= 0xF0) return special[b - 0xF0];
    return (static_cast<int>(b) - 120) * 0.731;
}

Measurement measurement_from(const std::uint8_t* p) {
    Measurement m;
    m.mode = static_cast<Mode>(p[0] % 3);
    m.found = p[1] & 1;
    m.camera_connected = p[1] & 2;
    m.fault = p[1] & 4;
    m.sequence = p[1] * 0x01000193u + p[2];
    m.frame_id = static_cast<std::uint32_t>(p[3]) << 8;
    const int age_ms = (static_cast<int>(p[2]) | (static_cast<int>(p[3]) << 8)) - 1000;  // some in the future
    m.capture_time = kNow - std::chrono::milliseconds(age_ms);
    double* values[] = {&m.groove_offset_mm, &m.calibration_offset_mm, &m.spacing_mm,
                        &m.heading_deg,      &m.curvature_per_m,       &m.confidence_groove,
                        &m.confidence_calibration, &m.fps,            &m.latency_ms};
    for (int i = 0; i < 9; ++i) *values[i] = value_from(p[4 + i]);
    return m;
}

struct Connection {
    std::vector<std::uint8_t> in;   // Server::Connection::in
    std::vector<std::uint8_t> out;  // every reply, in order
    bool dropped = false;
    std::size_t requests = 0;
};

// One recv() worth of bytes, framed by the server's own split_frames() as
// Server::service_input() does.
void receive(Connection& c, RequestHandler& h, std::span<const std::uint8_t> piece,
             const std::optional<Measurement>& latest) {
    c.in.insert(c.in.end(), piece.begin(), piece.end());
    const std::uint8_t* const begin = c.in.data();
    const std::uint8_t* const end = begin + c.in.size();
    const FrameSplit split = split_frames(c.in, [&](std::span<const std::uint8_t> adu) {
        FUZZ_CHECK(adu.size() >= kMbapHeaderLength + 1 && adu.data() >= begin && adu.data() + adu.size() <= end,
                   "split_frames length");
        const std::size_t start = c.out.size();
        if (!h.handle(adu, latest, kNow, c.out)) {
            fuzz_finding("a well-framed request dropped the connection", fuzz_bytes(adu));
        }
        check_modbus_reply(adu, std::span<const std::uint8_t>(c.out).subspan(start));
        ++c.requests;
        return true;
    });
    if (split.invalid) {
        c.dropped = true;
        return;
    }
    if (split.consumed > 0) c.in.erase(c.in.begin(), c.in.begin() + static_cast<std::ptrdiff_t>(split.consumed));
}

// Piece sizes: mostly small (byte-by-byte to a few frames), sometimes a whole
// 4096-byte recv() buffer.
std::size_t next_piece(std::uint32_t& state) {
    state ^= state << 13;
    state ^= state >> 17;
    state ^= state << 5;
    switch (state % 8) {
        case 0:
        case 1: return 1;
        case 2: return 1 + (state >> 8) % 7;
        case 3:
        case 4: return 1 + (state >> 8) % 24;
        case 5: return 6 + (state >> 8) % 3;  // around the MBAP header
        case 6: return 1 + (state >> 8) % 300;
        default: return 4096;
    }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    if (size == 0) return 0;
    const std::uint8_t flags = data[0];
    std::size_t pos = 1;
    std::optional<Measurement> latest;
    if (flags & 1) {
        if (size < pos + 13) return 0;
        latest = measurement_from(data + pos);
        pos += 13;
    }
    const std::span<const std::uint8_t> stream(data + pos, size - pos);

    HandlerConfig config;
    config.encode.float_order = (flags & 2) ? WordOrder::kCdab : WordOrder::kAbcd;
    config.encode.heartbeat_epoch = kNow - std::chrono::milliseconds(flags * 977);
    config.limits.job_count = static_cast<std::uint16_t>(1 + (flags >> 2) % 4);  // 1..4 jobs: register 70's range
    Counters counters_whole, counters_pieces;
    RequestHandler whole_handler(config, counters_whole);
    RequestHandler piece_handler(config, counters_pieces);

    Connection whole;
    receive(whole, whole_handler, stream, latest);

    Connection pieces;
    std::uint32_t state = 0x9E3779B9u ^ (static_cast<std::uint32_t>(flags >> 3) * 0x85EBCA6Bu);
    for (std::size_t at = 0; at < stream.size() && !pieces.dropped;) {
        const std::size_t n = (flags >> 3) == 0 ? stream.size() : std::min(next_piece(state), stream.size() - at);
        receive(pieces, piece_handler, stream.subspan(at, n), latest);
        at += n;
    }

    const auto input = fuzz_bytes({data, size});
    FUZZ_CHECK(pieces.dropped == whole.dropped, "the drop decision depends on how the stream was cut", input);
    FUZZ_CHECK(pieces.requests == whole.requests, "the number of requests depends on the cut", input);
    FUZZ_CHECK(pieces.out == whole.out, "the replies depend on how the stream was cut", input);
    if (!whole.dropped) FUZZ_CHECK(pieces.in == whole.in, "the buffered tail depends on the cut", input);
    const CommandState a = whole_handler.command_state(), b = piece_handler.command_state();
    FUZZ_CHECK(a.enable == b.enable && a.travel_speed_mm_s == b.travel_speed_mm_s &&
                   a.expected_spacing_x100 == b.expected_spacing_x100 && a.plc_heartbeat == b.plc_heartbeat &&
                   a.redetect_requests == b.redetect_requests && a.reset_requests == b.reset_requests,
               "the command state depends on the cut", input);
    check_command_state(a, config.limits);
    const CountersSnapshot ca = counters_whole.snapshot(), cb = counters_pieces.snapshot();
    FUZZ_CHECK(ca.requests_total == whole.requests && cb.requests_total == pieces.requests, "requests counter", input);
    return 0;
}
