// Shared by the Modbus fuzz targets: the reply every well-framed request must
// get (docs/registers.md, protocol/request_handler.hpp). Internal linkage only.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>

#include "protocol/request_handler.hpp"
#include "tests/fuzz/fuzz_support.hpp"

namespace {

std::string_view fuzz_bytes(std::span<const std::uint8_t> b) {
    return {reinterpret_cast<const char*>(b.data()), b.size()};
}

unsigned fuzz_be16(const std::uint8_t* p) { return (static_cast<unsigned>(p[0]) << 8) | p[1]; }

// `req` is one complete ADU (check_frame), `reply` what handle() appended for it.
void check_modbus_reply(std::span<const std::uint8_t> req, std::span<const std::uint8_t> reply) {
    const auto r = fuzz_bytes(req);
    FUZZ_CHECK(reply.size() >= 9 && reply.size() <= protocol::kMaxAduLength, "reply size", r);
    std::size_t len = 0;
    FUZZ_CHECK(protocol::check_frame(reply, &len) == protocol::FrameStatus::kComplete && len == reply.size(),
               "the reply is not one well-framed ADU", r, fuzz_bytes(reply));
    FUZZ_CHECK(reply[0] == req[0] && reply[1] == req[1], "transaction id not echoed", r, fuzz_bytes(reply));
    FUZZ_CHECK(reply[6] == req[6], "unit id not echoed", r, fuzz_bytes(reply));
    const std::uint8_t fc = req[7];
    const std::size_t pdu_len = req.size() - protocol::kMbapHeaderLength;
    if (reply[7] == (fc | 0x80)) {
        FUZZ_CHECK(reply.size() == 9 && reply[8] >= 1 && reply[8] <= 3, "exception reply", r, fuzz_bytes(reply));
        return;
    }
    FUZZ_CHECK(reply[7] == fc, "reply function code", r, fuzz_bytes(reply));
    switch (fc) {
        case 0x03:
        case 0x04: {
            FUZZ_CHECK(pdu_len == 5, "read served with a bad length", r);
            const unsigned address = fuzz_be16(&req[8]), quantity = fuzz_be16(&req[10]);
            FUZZ_CHECK(quantity >= 1 && quantity <= 125 && address + quantity <= protocol::reg::count,
                       "read outside the map served", r);
            FUZZ_CHECK(reply.size() == 9 + 2 * quantity && reply[8] == 2 * quantity, "read reply size", r,
                       fuzz_bytes(reply));
            break;
        }
        case 0x06:
            FUZZ_CHECK(pdu_len == 5 && reply.size() == req.size() &&
                           std::equal(reply.begin(), reply.end(), req.begin()),
                       "write single reply must echo the request", r, fuzz_bytes(reply));
            break;
        case 0x10:
            FUZZ_CHECK(reply.size() == 12 && std::equal(reply.begin() + 8, reply.end(), req.begin() + 8),
                       "write multiple reply must echo address and quantity", r, fuzz_bytes(reply));
            break;
        default: fuzz_finding("a normal reply for a function the server does not offer", r, fuzz_bytes(reply));
    }
}

// What the PLC can have set stays within the validated ranges.
void check_command_state(const protocol::CommandState& s, const protocol::CommandLimits& limits) {
    FUZZ_CHECK(s.travel_speed_mm_s <= limits.travel_speed_max_mm_s, "travel speed beyond the limit");
    FUZZ_CHECK(s.expected_spacing_x100 == 0 || (s.expected_spacing_x100 >= limits.expected_spacing_min_x100 &&
                                                s.expected_spacing_x100 <= limits.expected_spacing_max_x100),
               "expected spacing outside the limits");
    FUZZ_CHECK(s.job < limits.job_count, "job beyond the configured jobs");
}

}  // namespace
