// A small HTTP/1.1 server (Boost.Beast) on one port for /metrics, /snapshot.jpg,
// /status, /healthz and the live page. Defensive by default: a connection cap,
// a deadline on every read and write, small header and body limits; GET and
// HEAD, and POST for the write endpoints (the handler decides who may: the
// peer's address is in the request). The handler runs on the server's own I/O thread.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "clock/clock.hpp"
#include "clock/steady_clock.hpp"

namespace seamtrack::service::http {

struct Request {
    std::string method;   // "GET", "HEAD" or "POST" (others are answered 405 before the handler)
    std::string path;     // target without the query, e.g. "/status"
    std::string query;    // after '?', "" when none
    std::string remote;   // the peer's IP address ("127.0.0.1"), "" when unknown
};

struct Response {
    int status = 200;
    std::string content_type = "text/plain; charset=utf-8";
    std::string body;
    std::vector<std::pair<std::string, std::string>> headers;  // extra headers
};

using Handler = std::function<Response(const Request&)>;

struct ServerConfig {
    std::string host = "127.0.0.1";    // IPv4 literal
    std::uint16_t port = 8080;         // 0 = ephemeral, see HttpServer::port()
    // At the cap a newcomer takes the place of the connection that has waited
    // longest for a complete request (idle keep-alive or a request trickling in,
    // as slowloris does) if that wait is at least evict_min_wait; else the
    // newcomer gets 503 (or, in a flood, is closed at once).
    std::size_t max_connections = 32;
    std::chrono::milliseconds evict_min_wait{1000};
    std::chrono::milliseconds request_timeout{5000};  // whole request must arrive within this
    std::chrono::milliseconds write_timeout{10000};
    std::chrono::milliseconds keepalive_timeout{15000};  // idle between requests
    std::size_t max_request_bytes = 8192;  // header + body
};

struct ServerStats {
    std::uint64_t connections_accepted = 0;  // sessions started (refused ones not included)
    std::uint64_t connections_open = 0;
    std::uint64_t connections_refused = 0;  // over the cap, nobody to evict: 503 or closed
    std::uint64_t connections_evicted = 0;  // closed at the cap for a newcomer (waited longest for a request)
    std::uint64_t requests = 0;
    std::uint64_t bad_requests = 0;         // parse errors, too large, bad method
    std::uint64_t timeouts = 0;             // request/write deadlines hit (not idle keep-alive)
};

class HttpServer {
public:
    // `clock` measures how long a connection has waited for its request (eviction
    // at the cap); the read and write deadlines are Asio timers in real time.
    HttpServer(ServerConfig cfg, Handler handler, std::shared_ptr<const Clock> clock = steady_clock());
    ~HttpServer();  // stops  NOLINT(bugprone-exception-escape): see the definition
    HttpServer(const HttpServer&) = delete;
    HttpServer& operator=(const HttpServer&) = delete;

    // Binds (throws std::system_error naming host:port, e.g. address in use) and
    // starts the I/O thread. Once per instance (again: std::logic_error).
    void start();
    // Closes the listener and every connection, joins (forces after ~1 s);
    // idempotent. Not from the handler (std::logic_error: it would join itself).
    void stop();
    std::uint16_t port() const;  // bound port, after start()
    ServerStats stats() const;   // thread-safe

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

// The maintenance page served at "/" (self-contained HTML + JS, no external assets).
const std::string& live_page_html();

}  // namespace seamtrack::service::http
