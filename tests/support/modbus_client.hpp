// The tests' one Modbus TCP client (a mock PLC): one libmodbus connection to
// 127.0.0.1 (or `ip`), unit id 1, a bounded response timeout.
#pragma once

#include <modbus/modbus.h>

#include <cerrno>
#include <chrono>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "protocol/register_map.hpp"

namespace seamtrack::test {

class ModbusClient {
public:
    explicit ModbusClient(std::uint16_t port, std::chrono::milliseconds response_timeout = std::chrono::seconds(2),
                          std::string ip = "127.0.0.1")
        : port_(port), timeout_(response_timeout), ip_(std::move(ip)) {}
    ~ModbusClient() { close(); }
    ModbusClient(const ModbusClient&) = delete;
    ModbusClient& operator=(const ModbusClient&) = delete;

    // (Re)connects: a new libmodbus context each time; false when the server does not accept.
    bool connect() {
        close();
        ctx_ = modbus_new_tcp(ip_.c_str(), port_);
        if (ctx_ == nullptr) return false;
        const auto us = std::chrono::duration_cast<std::chrono::microseconds>(timeout_).count();
        modbus_set_response_timeout(ctx_, static_cast<std::uint32_t>(us / 1000000),
                                    static_cast<std::uint32_t>(us % 1000000));
        modbus_set_slave(ctx_, 1);
        if (modbus_connect(ctx_) != 0) {
            close();
            return false;
        }
        return true;
    }
    void close() {
        if (ctx_ != nullptr) {
            modbus_close(ctx_);
            modbus_free(ctx_);
        }
        ctx_ = nullptr;
    }
    bool connected() const { return ctx_ != nullptr; }

    // libmodbus return values: registers read / written, -1 on failure (errno says why).
    int read(int addr, int n, std::uint16_t* dst) { return ctx_ ? modbus_read_registers(ctx_, addr, n, dst) : -1; }
    int read_input(int addr, int n, std::uint16_t* dst) {
        return ctx_ ? modbus_read_input_registers(ctx_, addr, n, dst) : -1;
    }
    int write(int addr, std::uint16_t v) { return ctx_ ? modbus_write_register(ctx_, addr, v) : -1; }
    int write_many(int addr, const std::vector<std::uint16_t>& v) {
        return ctx_ ? modbus_write_registers(ctx_, addr, static_cast<int>(v.size()), v.data()) : -1;
    }
    // Every register (0 .. reg::count - 1) in one request: one consistent image, or nullopt.
    std::optional<std::vector<std::uint16_t>> read_all() {
        std::vector<std::uint16_t> r(protocol::reg::count);
        if (read(0, protocol::reg::count, r.data()) != protocol::reg::count) return std::nullopt;
        return r;
    }
    // Sends a raw PDU (unit id + function + data); returns the exception code
    // (errno - MODBUS_ENOBASE) for an exception reply, 0 for a normal reply,
    // -1 for any other failure.
    int raw(const std::vector<std::uint8_t>& unit_and_pdu) {
        if (ctx_ == nullptr) return -1;
        if (modbus_send_raw_request(ctx_, const_cast<std::uint8_t*>(unit_and_pdu.data()),
                                    static_cast<int>(unit_and_pdu.size())) < 0)
            return -1;
        std::uint8_t rsp[MODBUS_TCP_MAX_ADU_LENGTH];
        const int rc = modbus_receive_confirmation(ctx_, rsp);
        if (rc >= 0) {
            if (rc > 7 && (rsp[7] & 0x80)) return rsp[8];
            return 0;
        }
        if (errno > MODBUS_ENOBASE && errno < MODBUS_ENOBASE + 16) return errno - MODBUS_ENOBASE;
        return -1;
    }

private:
    std::uint16_t port_;
    std::chrono::milliseconds timeout_;
    std::string ip_;
    modbus_t* ctx_ = nullptr;
};

}  // namespace seamtrack::test
