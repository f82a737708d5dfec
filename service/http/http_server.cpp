// HttpServer: Boost.Beast HTTP/1.1 on one io_context and one I/O thread.
// All Beast/Asio code of the room lives in this translation unit.
//
// Per connection (Session):
//   accept -> [request_timeout] read header -> read body (limit = what is left of
//   max_request_bytes) -> handler -> [write_timeout] write -> keep-alive:
//   [keepalive_timeout] wait for the first byte of the next request -> ...
// Errors answered by the server itself (400/405/413/431/500/503) carry
// "Connection: close" (except 405 on an otherwise well-formed request). A close is
// "lingering": shut down the sending side, then discard what the peer still sends
// for a short while, so the peer reads our answer instead of a TCP reset.
#include "service/http/http_server.hpp"

#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/write.hpp>
#include <boost/beast/core/flat_buffer.hpp>
#include <boost/beast/core/tcp_stream.hpp>
#include <boost/beast/http/empty_body.hpp>
#include <boost/beast/http/error.hpp>
#include <boost/beast/http/read.hpp>
#include <boost/beast/http/string_body.hpp>
#include <boost/beast/http/write.hpp>

#include <algorithm>
#include <array>
#include <atomic>
#include <future>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <system_error>
#include <thread>
#include <unordered_set>
#include <vector>

#include "protocol/connection_policy.hpp"

namespace seamtrack::service::http {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace bhttp = boost::beast::http;
using tcp = asio::ip::tcp;

namespace {

constexpr std::chrono::milliseconds kLingerTimeout{300};  // discard peer data after our close
constexpr std::size_t kLingerMaxBytes = std::size_t{64} * 1024;
constexpr std::chrono::milliseconds kRefuseTimeout{200};  // 503 to a connection over the cap
constexpr std::chrono::milliseconds kAcceptRetry{50};     // after EMFILE and the like
constexpr std::chrono::milliseconds kStopGrace{1000};     // stop(): then force ioc.stop()

const char kRefuseResponse[] =
    "HTTP/1.1 503 Service Unavailable\r\n"
    "Server: seamtrack\r\n"
    "Content-Type: text/plain; charset=utf-8\r\n"
    "Content-Length: 29\r\n"
    "Cache-Control: no-store\r\n"
    "Retry-After: 1\r\n"
    "Connection: close\r\n"
    "\r\n"
    "too many connections, retry\r\n";
static_assert(sizeof("too many connections, retry\r\n") - 1 == 29);

std::uint64_t to_u64(std::size_t v) { return static_cast<std::uint64_t>(v); }

}  // namespace

// Something the server closes on stop(): sessions and 503 refusers.
struct Closable {
    virtual ~Closable() = default;
    virtual void close() = 0;
    // Since when it has waited for a complete request (nullopt: busy answering,
    // closed, or not a session): what eviction at the cap looks at.
    [[nodiscard]] virtual std::optional<SteadyTime> waiting_since() const {
        return std::nullopt;
    }
    // Closed, its aborted handlers not yet run: leaves its set soon, holds no slot.
    [[nodiscard]] virtual bool closing() const { return false; }
};

// The server's state. Not HttpServer::Impl itself (private in the header), so the
// session classes below can name it.
struct Core {
    ServerConfig cfg;
    Handler handler;
    std::shared_ptr<const Clock> clock;

    // Counters (read from any thread).
    std::atomic<std::uint64_t> accepted{0}, open{0}, refused{0}, evicted{0}, requests{0}, bad{0}, timeouts{0};
    std::atomic<std::uint16_t> bound_port{0};

    // Only touched on the I/O thread (and in ~Impl after the thread is gone).
    std::unordered_set<Closable*> live;     // sessions
    std::unordered_set<Closable*> refusers; // 503 in flight
    bool stopping = false;

    std::mutex lifecycle_mu;  // start()/stop()
    bool started = false;
    bool stopped = false;

    // Declared after everything the handlers reference: destroyed first.
    asio::io_context ioc{1};
    std::optional<tcp::acceptor> acceptor;
    std::optional<asio::steady_timer> accept_retry;
    std::thread thread;
    std::promise<void> thread_done;

    Core(ServerConfig c, Handler h, std::shared_ptr<const Clock> k)
        : cfg(std::move(c)), handler(std::move(h)), clock(std::move(k)) {}

    void do_accept();
    void on_accept(beast::error_code ec, tcp::socket socket);
    bool evict_one();  // at the cap: close the session waiting longest for a request, if long enough
    void shutdown_all();  // on the I/O thread
};

namespace {

// ---------------------------------------------------------------------------
// A connection that ends in a lingering close: after our last byte, what the
// peer still sends is read and discarded (at most kLingerMaxBytes, until the
// stream's deadline) until it closes, so it reads our answer, not a reset.
template <class Derived>
class LingeringConnection : public Closable, public std::enable_shared_from_this<Derived> {
protected:
    explicit LingeringConnection(tcp::socket&& sock) : stream_(std::move(sock)) {}

    void drain() {
        stream_.async_read_some(asio::buffer(scratch_),
                                [self = this->shared_from_this()](beast::error_code ec, std::size_t n) {
                                    self->drained_ += n;
                                    if (ec || self->drained_ > kLingerMaxBytes) return self->close();
                                    self->drain();
                                });
    }

    beast::tcp_stream stream_;

private:
    std::array<char, 1024> scratch_{};
    std::size_t drained_ = 0;
};

// ---------------------------------------------------------------------------
// 503 to a connection over the cap: non-blocking, tight deadline, then close.
class Refuser : public LingeringConnection<Refuser> {
public:
    Refuser(Core& s, tcp::socket&& sock) : LingeringConnection(std::move(sock)), srv_(s) {
        srv_.refusers.insert(this);
    }
    ~Refuser() override { srv_.refusers.erase(this); }

    void run() {
        stream_.expires_after(kRefuseTimeout);
        asio::async_write(stream_, asio::buffer(kRefuseResponse, sizeof(kRefuseResponse) - 1),
                          [self = shared_from_this()](beast::error_code ec, std::size_t) {
                              if (ec) return self->close();
                              beast::error_code ignored;
                              self->stream_.socket().shutdown(tcp::socket::shutdown_send, ignored);
                              self->drain();  // same deadline as the write: discard the request, wait for the FIN
                          });
    }
    void close() override { stream_.close(); }

private:
    Core& srv_;
};

// ---------------------------------------------------------------------------
class Session : public LingeringConnection<Session> {
public:
    Session(Core& s, tcp::socket&& sock) : LingeringConnection(std::move(sock)), srv_(s) {
        srv_.live.insert(this);
        srv_.open.store(to_u64(srv_.live.size()));
        srv_.accepted.fetch_add(1);
        beast::error_code ignored;
        stream_.socket().set_option(tcp::no_delay(true), ignored);
    }
    ~Session() override {
        srv_.live.erase(this);
        srv_.open.store(to_u64(srv_.live.size()));
    }

    void run() { read_request(); }

    void close() override {
        closed_ = true;
        stream_.close();
    }

    [[nodiscard]] std::optional<SteadyTime> waiting_since() const override {
        if (closed_) return std::nullopt;
        return waiting_since_;
    }
    [[nodiscard]] bool closing() const override { return closed_; }

private:
    // From the start of a wait for the next request (keep-alive idle included)
    // until the whole request is here; then nullopt while it is answered.
    void start_waiting() {
        if (!waiting_since_) waiting_since_ = srv_.clock->now();
    }

    // --- reading ------------------------------------------------------------
    // Between requests on a kept-alive connection: wait (keepalive_timeout) for the
    // first byte; only then does the request_timeout clock start.
    void wait_next_request() {
        if (buffer_.size() > 0) return read_request();  // pipelined bytes already here
        start_waiting();
        stream_.expires_after(srv_.cfg.keepalive_timeout);
        const std::size_t chunk = std::max<std::size_t>(512, std::min<std::size_t>(srv_.cfg.max_request_bytes, 16384));
        stream_.async_read_some(buffer_.prepare(chunk),
                                [self = shared_from_this()](beast::error_code ec, std::size_t n) {
                                    self->buffer_.commit(n);
                                    if (ec) return self->close();  // idle timeout, peer closed, stop()
                                    // A request begins: its wait counts from now, not from
                                    // the idle time before it (a browser's next poll).
                                    self->waiting_since_ = self->srv_.clock->now();
                                    self->read_request();
                                });
    }

    void read_request() {
        start_waiting();
        parser_.emplace();
        parser_->header_limit(static_cast<std::uint32_t>(std::min<std::size_t>(srv_.cfg.max_request_bytes, UINT32_MAX)));
        parser_->body_limit(srv_.cfg.max_request_bytes);
        stream_.expires_after(srv_.cfg.request_timeout);  // the whole request (header + body)
        bhttp::async_read_header(stream_, buffer_, *parser_,
                                 [self = shared_from_this()](beast::error_code ec, std::size_t n) {
                                     self->on_header(ec, n);
                                 });
    }

    void on_header(beast::error_code ec, std::size_t header_bytes) {
        if (ec) return on_read_error(ec);
        if (parser_->is_done()) return on_request();
        // Header and body together stay within max_request_bytes.
        // Beast checks a Content-Length against body_limit while parsing the header,
        // before we know the header's size: check the sum here; chunked bodies are
        // held to the remaining body_limit as they arrive.
        const std::size_t cap = srv_.cfg.max_request_bytes;
        const std::size_t left = header_bytes < cap ? cap - header_bytes : 0;
        if (const auto len = parser_->content_length(); len && *len > left) {
            srv_.bad.fetch_add(1);
            return send_error(413, "request body too large\n");
        }
        parser_->body_limit(left);
        bhttp::async_read(stream_, buffer_, *parser_,
                          [self = shared_from_this()](beast::error_code ec2, std::size_t) {
                              if (ec2) return self->on_read_error(ec2);
                              self->on_request();
                          });
    }

    void on_read_error(beast::error_code ec) {
        if (closed_ || ec == asio::error::operation_aborted) return close();
        if (ec == beast::error::timeout) {
            srv_.timeouts.fetch_add(1);
            return close();  // tcp_stream has closed the socket already
        }
        if (ec == bhttp::error::end_of_stream || ec == asio::error::eof ||
            ec == asio::error::connection_reset || ec == bhttp::error::partial_message) {
            return close();  // peer went away
        }
        if (ec.category() == bhttp::make_error_code(bhttp::error::header_limit).category()) {
            srv_.bad.fetch_add(1);
            if (ec == bhttp::error::header_limit)
                return send_error(431, "request header too large\n");
            if (ec == bhttp::error::body_limit)
                return send_error(413, "request body too large\n");
            return send_error(400, "bad request\n");
        }
        close();  // some socket error
    }

    // --- answering ------------------------------------------------------------
    void on_request() {
        waiting_since_.reset();
        srv_.requests.fetch_add(1);
        const auto& req = parser_->get();
        const unsigned version = req.version() == 10 ? 10 : 11;
        bool keep_alive = req.keep_alive();

        const auto method = req.method();
        if (method != bhttp::verb::get && method != bhttp::verb::head && method != bhttp::verb::post) {
            srv_.bad.fetch_add(1);
            Response r;
            r.status = 405;
            r.body = "method not allowed\n";
            r.headers.emplace_back("Allow", "GET, HEAD, POST");
            return send(std::move(r), version, keep_alive, false);
        }
        const std::string target(req.target());
        if (target.empty() || target.front() != '/') {
            srv_.bad.fetch_add(1);
            return send_error(400, "bad request target\n", version);
        }

        Request hreq;
        hreq.method = method == bhttp::verb::head ? "HEAD" : method == bhttp::verb::post ? "POST" : "GET";
        {
            beast::error_code ec;
            const auto peer = stream_.socket().remote_endpoint(ec);
            if (!ec) hreq.remote = peer.address().to_string();
        }
        const auto q = target.find('?');
        hreq.path = target.substr(0, q);
        hreq.query = q == std::string::npos ? std::string() : target.substr(q + 1);
        const bool head = method == bhttp::verb::head;

        Response r;
        try {
            if (srv_.handler) {
                r = srv_.handler(hreq);
            } else {
                r.status = 404;
                r.body = "not found\n";
            }
            if (r.status < 100 || r.status > 999) throw std::runtime_error("bad status");
        } catch (...) {
            r = Response{};
            r.status = 500;
            r.body = "internal server error\n";
        }
        send(std::move(r), version, keep_alive, head);
    }

    void send_error(int status, const char* text, unsigned version = 11) {
        Response r;
        r.status = status;
        r.body = text;
        send(std::move(r), version, false, false);
    }

    void send(Response r, unsigned version, bool keep_alive, bool head) {
        waiting_since_.reset();  // answering (also an error): not a candidate for eviction
        auto res = std::make_shared<bhttp::response<bhttp::string_body>>();
        res->version(version);
        res->result(static_cast<unsigned>(r.status));
        res->set(bhttp::field::server, "seamtrack");
        res->set(bhttp::field::content_type, r.content_type);
        bool has_cache_control = false;
        for (const auto& [name, value] : r.headers) {
            const auto f = bhttp::string_to_field(name);
            if (f == bhttp::field::content_length || f == bhttp::field::transfer_encoding ||
                f == bhttp::field::connection || f == bhttp::field::server)
                continue;  // framing and identity are ours
            if (f == bhttp::field::cache_control) has_cache_control = true;
            res->insert(name, value);
        }
        if (!has_cache_control) res->set(bhttp::field::cache_control, "no-store");
        const std::size_t length = r.body.size();
        if (!head) res->body() = std::move(r.body);
        res->content_length(length);
        res->keep_alive(keep_alive);
        if (!keep_alive) res->set(bhttp::field::connection, "close");

        stream_.expires_after(srv_.cfg.write_timeout);
        bhttp::async_write(stream_, *res,
                           [self = shared_from_this(), res, keep_alive](beast::error_code ec, std::size_t) {
                               if (ec) {
                                   if (ec == beast::error::timeout) self->srv_.timeouts.fetch_add(1);
                                   return self->close();
                               }
                               if (!keep_alive || self->closed_) return self->linger();
                               self->wait_next_request();
                           });
    }

    // Lingering close: FIN, then discard the peer's leftovers for a moment.
    void linger() {
        beast::error_code ignored;
        stream_.socket().shutdown(tcp::socket::shutdown_send, ignored);
        buffer_.consume(buffer_.size());
        stream_.expires_after(kLingerTimeout);
        drain();
    }

    Core& srv_;
    beast::flat_buffer buffer_;
    std::optional<bhttp::request_parser<bhttp::string_body>> parser_;
    bool closed_ = false;
    std::optional<SteadyTime> waiting_since_;
};

}  // namespace

// ---------------------------------------------------------------------------
void Core::do_accept() {
    if (stopping || !acceptor) return;
    acceptor->async_accept([this](beast::error_code ec, tcp::socket socket) {
        on_accept(ec, std::move(socket));
    });
}

void Core::on_accept(beast::error_code ec, tcp::socket socket) {
    if (stopping || ec == asio::error::operation_aborted) return;
    if (ec) {  // e.g. EMFILE: back off a little instead of spinning
        accept_retry.emplace(ioc);
        accept_retry->expires_after(kAcceptRetry);
        accept_retry->async_wait([this](beast::error_code e) {
            if (!e) do_accept();
        });
        return;
    }
    // Sessions already closed (an evicted one, say) hold no slot: they leave
    // `live` as soon as their aborted handlers ran.
    const auto active = static_cast<std::size_t>(
        std::count_if(live.begin(), live.end(), [](const Closable* c) { return !c->closing(); }));
    if (active < cfg.max_connections || evict_one()) {
        std::make_shared<Session>(*this, std::move(socket))->run();
    } else {
        refused.fetch_add(1);
        if (refusers.size() < std::max<std::size_t>(cfg.max_connections, 8)) {
            std::make_shared<Refuser>(*this, std::move(socket))->run();
        } else {
            beast::error_code ignored;
            socket.close(ignored);  // flood: not even a 503
        }
    }
    do_accept();
}

bool Core::evict_one() {
    // The Modbus server's policy (protocol/connection_policy): the connection
    // idle the longest, if at least evict_min_wait; one busy answering or closed
    // (no waiting_since) is like a Modbus connection with a partial frame: kept.
    const SteadyTime now = clock->now();
    std::vector<Closable*> sessions;
    std::vector<protocol::ConnectionTiming> timing;
    sessions.reserve(live.size());
    timing.reserve(live.size());
    for (Closable* c : live) {
        const auto since = c->waiting_since();
        protocol::ConnectionTiming t;
        t.partial = !since;
        t.last_request = since.value_or(now);
        sessions.push_back(c);
        timing.push_back(t);
    }
    const std::optional<std::size_t> victim = protocol::choose_eviction(timing, now, cfg.evict_min_wait);
    if (!victim) return false;
    sessions[*victim]->close();
    evicted.fetch_add(1);
    return true;
}

void Core::shutdown_all() {
    stopping = true;
    beast::error_code ignored;
    if (acceptor) acceptor->close(ignored);
    if (accept_retry) accept_retry->cancel();
    // close() does not destroy (handlers hold shared_ptrs), but copy anyway.
    const std::vector<Closable*> s(live.begin(), live.end());
    for (auto* c : s) c->close();
    const std::vector<Closable*> r(refusers.begin(), refusers.end());
    for (auto* c : r) c->close();
}

struct HttpServer::Impl : Core {
    using Core::Core;
};

// ---------------------------------------------------------------------------
HttpServer::HttpServer(ServerConfig cfg, Handler handler, std::shared_ptr<const Clock> clock)
    : impl_(std::make_unique<Impl>(std::move(cfg), std::move(handler), std::move(clock))) {}

// stop() throws only when called from the handler (I/O thread), a bug: terminating is right.
HttpServer::~HttpServer() { stop(); }  // NOLINT(bugprone-exception-escape)

void HttpServer::start() {
    std::lock_guard lock(impl_->lifecycle_mu);
    if (impl_->started) throw std::logic_error("HttpServer::start: already started");
    auto& im = *impl_;
    const std::string where = im.cfg.host + ":" + std::to_string(im.cfg.port);
    beast::error_code ec;
    const auto addr = asio::ip::make_address(im.cfg.host, ec);
    if (ec) throw std::system_error(ec, "http: bad listen address " + where);
    const tcp::endpoint ep(addr, im.cfg.port);

    tcp::acceptor acc(im.ioc);
    auto fail = [&](const char* what) {
        throw std::system_error(ec, std::string("http: cannot ") + what + " " + where);
    };
    acc.open(ep.protocol(), ec);
    if (ec) fail("open socket for");
    acc.set_option(asio::socket_base::reuse_address(true), ec);
    if (ec) fail("set SO_REUSEADDR on");
    acc.bind(ep, ec);
    if (ec) fail("bind");
    acc.listen(asio::socket_base::max_listen_connections, ec);
    if (ec) fail("listen on");
    const auto local = acc.local_endpoint(ec);
    if (ec) fail("query the bound port of");
    im.bound_port.store(local.port());
    im.acceptor.emplace(std::move(acc));

    im.started = true;
    im.do_accept();
    im.thread = std::thread([&im] {
        for (;;) {
            try {
                im.ioc.run();
                break;
            } catch (...) {
                // A handler let an exception escape (should not happen): keep serving.
            }
        }
        im.thread_done.set_value();
    });
}

void HttpServer::stop() {
    if (!impl_) return;
    std::lock_guard lock(impl_->lifecycle_mu);
    auto& im = *impl_;
    if (!im.started || im.stopped) return;
    if (im.thread.get_id() == std::this_thread::get_id())
        throw std::logic_error("HttpServer::stop: called from the handler (I/O thread)");
    im.stopped = true;
    auto done = im.thread_done.get_future();
    asio::post(im.ioc, [&im] { im.shutdown_all(); });
    // Everything is closed now: run() returns once the aborted handlers ran.
    if (done.wait_for(kStopGrace) != std::future_status::ready) im.ioc.stop();
    im.thread.join();
}

std::uint16_t HttpServer::port() const { return impl_->bound_port.load(); }

ServerStats HttpServer::stats() const {
    const auto& im = *impl_;
    ServerStats s;
    s.connections_accepted = im.accepted.load();
    s.connections_open = im.open.load();
    s.connections_refused = im.refused.load();
    s.connections_evicted = im.evicted.load();
    s.requests = im.requests.load();
    s.bad_requests = im.bad.load();
    s.timeouts = im.timeouts.load();
    return s;
}

}  // namespace seamtrack::service::http
