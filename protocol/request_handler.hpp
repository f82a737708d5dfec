// Socket-independent Modbus TCP request handling: MBAP framing/validation,
// function-code allow-list, address/value validation, command application and
// reply building with libmodbus (modbus_reply / modbus_reply_exception).
// Owned and used by exactly one thread (the server thread); the libmodbus
// context and mapping never leave it.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "protocol/clock.hpp"
#include "protocol/commands.hpp"
#include "protocol/counters.hpp"
#include "protocol/measurement.hpp"
#include "protocol/register_map.hpp"

struct _modbus;
struct _modbus_mapping_t;

namespace protocol {

inline constexpr std::size_t kMbapHeaderLength = 7;
inline constexpr std::size_t kMaxAduLength = 260;

enum class FrameStatus { kIncomplete, kComplete, kInvalid };

// Inspects the start of a receive buffer. kComplete -> *adu_length is the
// length of the first ADU. kInvalid -> the MBAP header is bad (protocol id != 0
// or length field outside 2..254): the connection must be dropped.
[[nodiscard]] FrameStatus check_frame(std::span<const std::uint8_t> buffer, std::size_t* adu_length);

// What split_frames() did with a receive buffer.
struct FrameSplit {
    std::size_t consumed = 0;  // bytes of the complete ADUs handed on; the rest is an incomplete tail
    bool invalid = false;      // bad framing at `consumed`: drop the connection
    bool stopped = false;      // on_frame returned false: drop the connection
};

// The server's framing of one connection's receive buffer (Server::service_input,
// and the Modbus fuzzer drives this same function): hands each complete ADU at
// the front of `buffer` to on_frame(std::span<const std::uint8_t>) -> bool, in
// order, until the buffer holds only an incomplete tail, the framing is invalid,
// or on_frame returns false.
template <class OnFrame>
FrameSplit split_frames(std::span<const std::uint8_t> buffer, OnFrame&& on_frame) {
    FrameSplit r;
    for (;;) {
        std::size_t len = 0;
        const FrameStatus st = check_frame(buffer.subspan(r.consumed), &len);
        if (st == FrameStatus::kIncomplete) return r;
        if (st == FrameStatus::kInvalid) {
            r.invalid = true;
            return r;
        }
        if (!on_frame(buffer.subspan(r.consumed, len))) {
            r.stopped = true;
            return r;
        }
        r.consumed += len;
    }
}

struct HandlerConfig {
    EncodeOptions encode{};
    CommandLimits limits{};
    CommandState initial_commands{};
};

class RequestHandler {
public:
    RequestHandler(const HandlerConfig& config, Counters& counters);
    ~RequestHandler();
    RequestHandler(const RequestHandler&) = delete;
    RequestHandler& operator=(const RequestHandler&) = delete;

    void set_command_callback(CommandCallback cb) { callback_ = std::move(cb); }

    // Handles one complete ADU (as delimited by check_frame). Appends the reply
    // (normal or exception) to `out` and returns true, or returns false if the
    // connection must be dropped (bad framing). `latest` is the newest
    // measurement, encoded into the mapping just before the reply.
    bool handle(std::span<const std::uint8_t> adu, const std::optional<Measurement>& latest,
                SteadyTime now, std::vector<std::uint8_t>& out);

    [[nodiscard]] const CommandState& command_state() const { return commands_; }

private:
    // One per function code served; pdu = the ADU after the MBAP header.
    bool handle_read(std::span<const std::uint8_t> adu, std::span<const std::uint8_t> pdu,
                     const std::optional<Measurement>& latest, SteadyTime now, std::vector<std::uint8_t>& out);
    bool handle_write_single(std::span<const std::uint8_t> adu, std::span<const std::uint8_t> pdu,
                             const std::optional<Measurement>& latest, SteadyTime now, std::vector<std::uint8_t>& out);
    bool handle_write_multiple(std::span<const std::uint8_t> adu, std::span<const std::uint8_t> pdu,
                               const std::optional<Measurement>& latest, SteadyTime now,
                               std::vector<std::uint8_t>& out);
    bool reject_command(std::span<const std::uint8_t> adu, unsigned code, std::vector<std::uint8_t>& out);
    bool accept_commands(std::span<const std::uint8_t> adu, const std::vector<Command>& emitted,
                         const std::optional<Measurement>& latest, SteadyTime now, std::vector<std::uint8_t>& out);
    bool reply_exception(std::span<const std::uint8_t> adu, unsigned code, std::vector<std::uint8_t>& out);
    bool reply_normal(std::span<const std::uint8_t> adu, std::vector<std::uint8_t>& out);
    bool collect_reply(int rc, std::vector<std::uint8_t>& out);
    void refresh(const std::optional<Measurement>& latest, SteadyTime now);
    void apply_write(std::uint16_t address, std::uint16_t value, SteadyTime now,
                     std::vector<Command>& emitted);

    HandlerConfig config_;
    Counters& counters_;
    CommandState commands_;
    std::uint16_t command_counter_ = 0;
    std::uint16_t last_command_error_ = 0;
    CommandCallback callback_;
    RegisterImage image_{};
    _modbus* ctx_ = nullptr;
    _modbus_mapping_t* mapping_ = nullptr;
    int reply_fd_[2] = {-1, -1};  // socketpair: libmodbus sends into [0], we read [1]
};

}  // namespace protocol
