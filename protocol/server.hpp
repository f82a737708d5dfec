// Modbus TCP server for the robot PLC.
//
//   protocol::ServerConfig cfg;            // bind 127.0.0.1:1502, stale 200 ms, 16 connections ...
//   protocol::Server server(cfg);          // optional 2nd arg: std::shared_ptr<const Clock>
//   server.set_command_callback(cb);       // before start(); runs on the server thread
//   server.start();                        // binds (throws std::system_error) + starts the thread
//   server.publish(measurement);           // any thread, any rate
//   server.counters(); server.command_state();
//   server.stop();                         // also done by the destructor
//
// One thread owns the libmodbus context, the mapping and all sockets. publish()
// only swaps a mutex-protected latest snapshot; the server thread encodes that
// snapshot into the mapping just before each reply, so one request always sees
// one measurement.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "protocol/clock.hpp"
#include "protocol/commands.hpp"
#include "protocol/connection_policy.hpp"
#include "protocol/counters.hpp"
#include "protocol/measurement.hpp"
#include "protocol/register_map.hpp"

namespace protocol {

class RequestHandler;

struct ServerConfig {
    std::string bind_address = "127.0.0.1";  // IPv4 literal; loopback unless configured
    std::uint16_t port = 1502;             // 0 = ephemeral (see Server::port())
    std::chrono::milliseconds stale_limit{200};
    WordOrder float_word_order = WordOrder::kAbcd;
    std::size_t max_connections = 16;
    std::chrono::milliseconds evict_min_idle{1000};  // at the cap, drop the oldest connection idle >= this
    TimeoutLimits timeouts{};                        // byte 50 ms, frame 500 ms, idle 60 s
    std::vector<std::string> allowed_clients;        // IPv4 literals; empty = everyone
    CommandLimits command_limits{};
    bool initial_enable = true;
    std::chrono::milliseconds housekeeping_interval{10};  // timeout checks (poll timeout)
    std::size_t max_pending_output = std::size_t{64} * 1024;  // client not reading its replies -> dropped
};

class Server {
public:
    explicit Server(ServerConfig config, std::shared_ptr<const Clock> clock = std::make_shared<SteadyClock>());
    ~Server();
    Server(const Server&) = delete;
    Server& operator=(const Server&) = delete;

    void set_command_callback(CommandCallback cb);  // call before start()
    void start();
    void stop();
    [[nodiscard]] bool running() const;
    [[nodiscard]] std::uint16_t port() const;  // bound port (valid after start())

    void publish(const Measurement& m);
    void clear_measurement();  // back to "no measurement" (stale)

    [[nodiscard]] CountersSnapshot counters() const { return counters_.snapshot(); }
    [[nodiscard]] CommandState command_state() const;

private:
    struct Connection;
    void run();
    void accept_new(SteadyTime now);
    void reap_closed(SteadyTime now);
    bool service_input(Connection& c, SteadyTime now);
    bool flush_output(Connection& c);
    void close_connection(std::size_t index);

    ServerConfig config_;
    std::shared_ptr<const Clock> clock_;
    Counters counters_;
    CommandCallback callback_;

    mutable std::mutex snapshot_mutex_;
    std::optional<Measurement> latest_;

    mutable std::mutex command_mutex_;
    CommandState command_state_;

    int listen_fd_ = -1;
    int wake_fd_ = -1;
    std::uint16_t bound_port_ = 0;
    std::vector<std::uint32_t> allowed_;  // network byte order
    std::vector<std::unique_ptr<Connection>> connections_;  // server thread only
    std::unique_ptr<RequestHandler> handler_;               // server thread only (after start)
    bool accept_backoff_ = false;                           // server thread only
    std::atomic<bool> stop_requested_{false};
    std::thread thread_;
    bool running_ = false;  // guarded by lifecycle_mutex_
    mutable std::mutex lifecycle_mutex_;
};

}  // namespace protocol
