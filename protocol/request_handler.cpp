#include "protocol/request_handler.hpp"

#include <fcntl.h>
#include <modbus/modbus.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <stdexcept>
#include <system_error>

namespace protocol {

namespace {

constexpr std::uint8_t kFcReadHolding = 0x03;
constexpr std::uint8_t kFcReadInput = 0x04;
constexpr std::uint8_t kFcWriteSingle = 0x06;
constexpr std::uint8_t kFcWriteMultiple = 0x10;

std::uint16_t be16(const std::uint8_t* p) {
    return static_cast<std::uint16_t>((static_cast<unsigned>(p[0]) << 8) | p[1]);
}

bool in_command_block(unsigned address, unsigned quantity) {
    return address >= reg::command_block && address + quantity <= reg::command_block_end;
}

}  // namespace

FrameStatus check_frame(std::span<const std::uint8_t> buffer, std::size_t* adu_length) {
    if (buffer.size() < 6) {
        // Reject a bad protocol id as soon as it is visible.
        if (buffer.size() >= 4 && be16(buffer.data() + 2) != 0) return FrameStatus::kInvalid;
        return FrameStatus::kIncomplete;
    }
    const std::uint16_t protocol_id = be16(buffer.data() + 2);
    const std::uint16_t length = be16(buffer.data() + 4);  // unit id + PDU
    if (protocol_id != 0 || length < 2 || length > 1 + MODBUS_MAX_PDU_LENGTH) return FrameStatus::kInvalid;
    const std::size_t total = 6u + length;
    if (buffer.size() < total) return FrameStatus::kIncomplete;
    if (adu_length) *adu_length = total;
    return FrameStatus::kComplete;
}

RequestHandler::RequestHandler(const HandlerConfig& config, Counters& counters)
    : config_(config), counters_(counters), commands_(config.initial_commands) {
    if (::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, reply_fd_) != 0)
        throw std::system_error(errno, std::generic_category(), "socketpair");
    ::fcntl(reply_fd_[1], F_SETFL, ::fcntl(reply_fd_[1], F_GETFL) | O_NONBLOCK);
    // The context is only used to build and "send" replies into the socketpair;
    // the address is never connected to.
    ctx_ = modbus_new_tcp("127.0.0.1", 502);
    mapping_ = modbus_mapping_new(0, 0, reg::count, reg::count);
    if (!ctx_ || !mapping_) {
        if (ctx_) modbus_free(ctx_);
        if (mapping_) modbus_mapping_free(mapping_);
        ::close(reply_fd_[0]);
        ::close(reply_fd_[1]);
        throw std::runtime_error("libmodbus: cannot create context/mapping");
    }
    modbus_set_socket(ctx_, reply_fd_[0]);
    modbus_set_error_recovery(ctx_, MODBUS_ERROR_RECOVERY_NONE);
    modbus_set_byte_timeout(ctx_, 0, 50000);
}

RequestHandler::~RequestHandler() {
    modbus_set_socket(ctx_, -1);
    modbus_free(ctx_);
    modbus_mapping_free(mapping_);
    ::close(reply_fd_[0]);
    ::close(reply_fd_[1]);
}

void RequestHandler::refresh(const std::optional<Measurement>& latest, SteadyTime now) {
    ImageExtras extras{commands_, command_counter_, last_command_error_};
    encode_image(image_, latest, now, config_.encode, extras);
    for (std::size_t i = 0; i < image_.size(); ++i) {
        mapping_->tab_registers[i] = image_[i];
        mapping_->tab_input_registers[i] = image_[i];
    }
}

bool RequestHandler::collect_reply(int rc, std::vector<std::uint8_t>& out) {
    // modbus_reply() has written the whole reply into the socketpair before
    // returning; normally one recv() takes it all.
    std::uint8_t buf[512];
    std::size_t got = 0;
    const std::size_t want = rc > 0 ? static_cast<std::size_t>(rc) : 0;
    for (int i = 0; i < 4; ++i) {
        const ssize_t n = ::recv(reply_fd_[1], buf, sizeof buf, 0);
        if (n <= 0) break;
        out.insert(out.end(), buf, buf + n);
        got += static_cast<std::size_t>(n);
        if (rc > 0 && got >= want) break;
    }
    return rc > 0 && got == want;
}

bool RequestHandler::reply_exception(std::span<const std::uint8_t> adu, unsigned code,
                                     std::vector<std::uint8_t>& out) {
    Counters::inc(counters_.exceptions_total);
    Counters::inc(counters_.exceptions_by_code[code & 0x0F]);
    const std::size_t start = out.size();
    const int rc = modbus_reply_exception(ctx_, adu.data(), code);
    const bool ok = collect_reply(rc, out);
    // libmodbus builds the exception function code as (fc + 0x80) & 0xFF, which
    // wraps for fc >= 0x80; the correct value is fc | 0x80.
    if (ok && out.size() > start + kMbapHeaderLength)
        out[start + kMbapHeaderLength] = static_cast<std::uint8_t>(adu[kMbapHeaderLength] | 0x80);
    return ok;
}

bool RequestHandler::reply_normal(std::span<const std::uint8_t> adu, std::vector<std::uint8_t>& out) {
    const int rc = modbus_reply(ctx_, adu.data(), static_cast<int>(adu.size()), mapping_);
    return collect_reply(rc, out);
}

void RequestHandler::apply_write(std::uint16_t address, std::uint16_t value, SteadyTime now,
                                 std::vector<Command>& emitted) {
    switch (address) {
        case reg::cmd_enable:
            if (value != 0 && !commands_.enable) commands_.enabled_since = now;  // a rewritten 1 is no new enable
            commands_.enable = value != 0;
            emitted.push_back({CommandKind::kEnable, value});
            break;
        case reg::cmd_force_redetect:
            if (value == 1) {
                ++commands_.redetect_requests;
                emitted.push_back({CommandKind::kForceRedetect, value});
            }
            break;
        case reg::cmd_reset_counters:
            if (value == 1) {
                ++commands_.reset_requests;
                emitted.push_back({CommandKind::kResetCounters, value});
            }
            break;
        case reg::cmd_travel_speed:
            commands_.travel_speed_mm_s = value;
            emitted.push_back({CommandKind::kTravelSpeed, value});
            break;
        case reg::cmd_expected_spacing:
            commands_.expected_spacing_x100 = value;
            emitted.push_back({CommandKind::kExpectedSpacing, value});
            break;
        case reg::cmd_plc_heartbeat:
            if (value != commands_.plc_heartbeat) commands_.plc_heartbeat_changed = now;
            commands_.plc_heartbeat = value;
            emitted.push_back({CommandKind::kPlcHeartbeat, value});
            break;
        case reg::cmd_job:
            commands_.job = value;
            emitted.push_back({CommandKind::kJob, value});
            break;
        default: break;
    }
}

bool RequestHandler::handle(std::span<const std::uint8_t> adu, const std::optional<Measurement>& latest,
                            SteadyTime now, std::vector<std::uint8_t>& out) {
    std::size_t len = 0;
    if (check_frame(adu, &len) != FrameStatus::kComplete || len != adu.size()) {
        Counters::inc(counters_.frames_malformed);
        return false;
    }
    const std::span<const std::uint8_t> pdu = adu.subspan(kMbapHeaderLength);  // function code + data
    const std::uint8_t fc = pdu[0];
    Counters::inc(counters_.requests_total);
    Counters::inc(counters_.requests_by_function[fc]);

    switch (fc) {
        case kFcReadHolding:
        case kFcReadInput: return handle_read(adu, pdu, latest, now, out);
        case kFcWriteSingle: return handle_write_single(adu, pdu, latest, now, out);
        case kFcWriteMultiple: return handle_write_multiple(adu, pdu, latest, now, out);
        default:
            // Not served: everything else (incl. 0x17, whose libmodbus 3.1.6
            // implementation must never be reached) gets ILLEGAL_FUNCTION.
            return reply_exception(adu, MODBUS_EXCEPTION_ILLEGAL_FUNCTION, out);
    }
}

// 03 / 04: both read the same image.
bool RequestHandler::handle_read(std::span<const std::uint8_t> adu, std::span<const std::uint8_t> pdu,
                                 const std::optional<Measurement>& latest, SteadyTime now,
                                 std::vector<std::uint8_t>& out) {
    if (pdu.size() != 5) return reply_exception(adu, MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE, out);
    const unsigned address = be16(pdu.data() + 1);
    const unsigned quantity = be16(pdu.data() + 3);
    if (quantity < 1 || quantity > MODBUS_MAX_READ_REGISTERS)
        return reply_exception(adu, MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE, out);
    if (address + quantity > reg::count) return reply_exception(adu, MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS, out);
    refresh(latest, now);
    return reply_normal(adu, out);
}

// 06: one command register.
bool RequestHandler::handle_write_single(std::span<const std::uint8_t> adu, std::span<const std::uint8_t> pdu,
                                         const std::optional<Measurement>& latest, SteadyTime now,
                                         std::vector<std::uint8_t>& out) {
    if (pdu.size() != 5) return reject_command(adu, MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE, out);
    const std::uint16_t address = be16(pdu.data() + 1);
    const std::uint16_t value = be16(pdu.data() + 3);
    if (!in_command_block(address, 1)) return reject_command(adu, MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS, out);
    if (!command_value_valid(address, value, config_.limits))
        return reject_command(adu, MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE, out);
    std::vector<Command> emitted;
    apply_write(address, value, now, emitted);
    return accept_commands(adu, emitted, latest, now, out);
}

// 16: consecutive command registers, all valid or none written.
bool RequestHandler::handle_write_multiple(std::span<const std::uint8_t> adu, std::span<const std::uint8_t> pdu,
                                           const std::optional<Measurement>& latest, SteadyTime now,
                                           std::vector<std::uint8_t>& out) {
    if (pdu.size() < 6) return reject_command(adu, MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE, out);
    const unsigned address = be16(pdu.data() + 1);
    const unsigned quantity = be16(pdu.data() + 3);
    const unsigned byte_count = pdu[5];
    if (quantity < 1 || quantity > MODBUS_MAX_WRITE_REGISTERS || byte_count != 2 * quantity ||
        pdu.size() != 6 + byte_count)
        return reject_command(adu, MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE, out);
    if (!in_command_block(address, quantity)) return reject_command(adu, MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS, out);
    for (std::size_t i = 0; i < quantity; ++i)
        if (!command_value_valid(static_cast<std::uint16_t>(address + i), be16(pdu.data() + 6 + 2 * i), config_.limits))
            return reject_command(adu, MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE, out);
    std::vector<Command> emitted;
    for (std::size_t i = 0; i < quantity; ++i)
        apply_write(static_cast<std::uint16_t>(address + i), be16(pdu.data() + 6 + 2 * i), now, emitted);
    return accept_commands(adu, emitted, latest, now, out);
}

// A refused write: counted, its code kept for the last_command_error register, an exception reply.
bool RequestHandler::reject_command(std::span<const std::uint8_t> adu, unsigned code, std::vector<std::uint8_t>& out) {
    Counters::inc(counters_.commands_rejected);
    last_command_error_ = static_cast<std::uint16_t>(code);
    return reply_exception(adu, code, out);
}

// An applied write: counted, replied from the new state, then the commands handed on.
bool RequestHandler::accept_commands(std::span<const std::uint8_t> adu, const std::vector<Command>& emitted,
                                     const std::optional<Measurement>& latest, SteadyTime now,
                                     std::vector<std::uint8_t>& out) {
    ++command_counter_;
    Counters::inc(counters_.commands_accepted);
    refresh(latest, now);
    const bool ok = reply_normal(adu, out);
    refresh(latest, now);  // pulses back to 0, mapping == command state
    if (callback_)
        for (const auto& c : emitted) callback_(c);
    return ok;
}

}  // namespace protocol
