// libFuzzer target: feeds arbitrary byte streams through the same framing and
// request handling the server uses (check_frame + RequestHandler::handle).
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "protocol/request_handler.hpp"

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
        if (st != FrameStatus::complete) break;
        out.clear();
        if (!handler().handle(in.first(len), latest, now, out)) break;
        if (out.size() < 9 || out.size() > kMaxAduLength) __builtin_trap();
        in = in.subspan(len);
    }
    return 0;
}
