// libFuzzer target: the Modbus TCP request path (moved from protocol/). Feeds
// the input as one received byte stream through the same framing and request
// handling the server uses (check_frame + RequestHandler::handle), frame by
// frame, until the stream ends, is incomplete or the framing is bad.
//
// Every complete frame must get exactly one well-formed reply (handle() returns
// true: its "false" is for bad framing only): header echoed, normal replies only
// for 03/04/06/16 with the right size, exceptions 01..03 otherwise; and what the
// writes leave in the command state stays within the validated limits. Input
// bit 0 of the first byte: a measurement is published (else none yet).
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "protocol/request_handler.hpp"
#include "tests/fuzz/fuzz_modbus_support.hpp"

namespace {

protocol::Counters& counters() {
    static protocol::Counters c;
    return c;
}

protocol::RequestHandler& handler() {
    static protocol::RequestHandler h(protocol::HandlerConfig{}, counters());
    return h;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    using namespace protocol;
    std::optional<Measurement> latest;
    if (size > 0 && (data[0] & 1)) {
        Measurement m;
        m.sequence = size;
        m.found = true;
        m.camera_connected = true;
        m.groove_offset_mm = static_cast<double>(size) * 0.1;
        latest = m;
    }
    const SteadyTime now = SteadyTime{} + std::chrono::milliseconds(size);
    std::vector<std::uint8_t> out;
    std::span<const std::uint8_t> in(data, size);
    while (!in.empty()) {
        std::size_t len = 0;
        const auto st = check_frame(in, &len);
        if (st != FrameStatus::kComplete) break;
        out.clear();
        FUZZ_CHECK(handler().handle(in.first(len), latest, now, out), "a well-framed request dropped the connection",
                   fuzz_bytes(in.first(len)));
        check_modbus_reply(in.first(len), out);
        check_command_state(handler().command_state(), CommandLimits{});
        in = in.subspan(len);
    }
    return 0;
}
