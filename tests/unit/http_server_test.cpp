// HttpServer over real loopback sockets (ephemeral ports), with a plain POSIX client.
#include "service/http/http_server.hpp"
#include "tests/unit/http_test_client.hpp"

#include <gtest/gtest.h>

#include <mutex>

#include "clock/fake_clock.hpp"

#include <atomic>
#include <stdexcept>
#include <system_error>
#include <thread>
#include <vector>

namespace {

namespace sh = seamtrack::service::http;
namespace th = seamtrack::test::http;
using namespace std::chrono_literals;
using th::Clock;

sh::Response demo_handler(const sh::Request& req) {
    sh::Response r;
    if (req.path == "/hello") {
        r.body = "hello";
    } else if (req.path == "/echo") {
        r.body = req.method + "|" + req.path + "|" + req.query;
    } else if (req.path == "/cached") {
        r.body = "c";
        r.headers.emplace_back("Cache-Control", "max-age=5");
        r.headers.emplace_back("X-Extra", "yes");
    } else if (req.path == "/throw") {
        throw std::runtime_error("secret internal detail");
    } else if (req.path == "/json") {
        r.content_type = "application/json";
        r.body = "{}";
    } else {
        r.status = 404;
        r.body = "not found\n";
    }
    return r;
}

sh::ServerConfig test_config() {
    sh::ServerConfig cfg;
    cfg.host = "127.0.0.1";
    cfg.port = 0;
    return cfg;
}

struct Started {
    explicit Started(sh::ServerConfig cfg = test_config(), sh::Handler h = demo_handler,
                     std::shared_ptr<const seamtrack::Clock> clock = seamtrack::steady_clock())
        : server(std::move(cfg), std::move(h), std::move(clock)) {
        server.start();
    }
    std::uint16_t port() const { return server.port(); }
    sh::HttpServer server;
};

// The server still answers a plain request (after what a test did to it).
void expect_still_serving(const Started& s) {
    auto ok = th::fetch(s.port(), "/hello");
    ASSERT_TRUE(ok);
    EXPECT_EQ(ok->status, 200);
}

// The next answer on `c` has `status`, says "Connection: close" and the server then
// closes the connection (`what`: which request, for the failure message).
void expect_final_answer(th::Conn& c, int status, const std::string& what = {}) {
    auto r = c.read_response();
    ASSERT_TRUE(r) << what;
    EXPECT_EQ(r->status, status) << what;
    EXPECT_EQ(r->header("connection"), "close") << what;
    EXPECT_TRUE(c.closed_by_peer()) << what;
}

// Polls a condition for at most `limit` (bounded in count and time).
template <class F>
bool eventually(F&& f, std::chrono::milliseconds limit = 2000ms) {
    const auto end = Clock::now() + limit;
    for (int i = 0; i < 400; ++i) {
        if (f()) return true;
        if (Clock::now() > end) break;
        std::this_thread::sleep_for(5ms);
    }
    return f();
}

TEST(HttpServer, BindsEphemeralPort) {
    Started s;
    EXPECT_NE(s.port(), 0);
}

TEST(HttpServer, BasicGet) {
    Started s;
    auto r = th::fetch(s.port(), "/hello");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 200);
    EXPECT_EQ(r->body, "hello");
    EXPECT_EQ(r->header("server"), "seamtrack");
    EXPECT_EQ(r->header("content-length"), "5");
    EXPECT_EQ(r->header("content-type"), "text/plain; charset=utf-8");
    EXPECT_EQ(r->header("cache-control"), "no-store");
    EXPECT_EQ(r->header("connection"), "close");  // the client asked for close
    EXPECT_GE(s.server.stats().requests, 1u);
}

TEST(HttpServer, ContentTypeAndExtraHeadersFromHandler) {
    Started s;
    auto j = th::fetch(s.port(), "/json");
    ASSERT_TRUE(j);
    EXPECT_EQ(j->header("content-type"), "application/json");
    EXPECT_EQ(j->body, "{}");
    auto c = th::fetch(s.port(), "/cached");
    ASSERT_TRUE(c);
    EXPECT_EQ(c->header("cache-control"), "max-age=5");  // the handler's own wins
    EXPECT_EQ(c->header("x-extra"), "yes");
}

TEST(HttpServer, HeadHasLengthButNoBody) {
    Started s;
    th::Conn c(s.port());
    ASSERT_TRUE(c.ok());
    ASSERT_TRUE(c.send(th::get_request("/hello", "HEAD")));
    auto r = c.read_response(/*head_request=*/true);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 200);
    EXPECT_EQ(r->header("content-length"), "5");
    EXPECT_TRUE(r->body.empty());
    // No body bytes follow: the next response on the same connection parses cleanly.
    ASSERT_TRUE(c.send(th::get_request("/echo?x=1")));
    auto r2 = c.read_response();
    ASSERT_TRUE(r2);
    EXPECT_EQ(r2->status, 200);
    EXPECT_EQ(r2->body, "GET|/echo|x=1");
}

TEST(HttpServer, HeadSeenByHandlerAsHead) {
    Started s;
    th::Conn c(s.port());
    ASSERT_TRUE(c.send(th::get_request("/echo", "HEAD", true)));
    auto r = c.read_response(true);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->header("content-length"), std::to_string(std::string("HEAD|/echo|").size()));
}

TEST(HttpServer, NotFoundFromHandler) {
    Started s;
    auto r = th::fetch(s.port(), "/nope");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 404);
    EXPECT_EQ(r->body, "not found\n");
}

TEST(HttpServer, PostReachesTheHandlerWithThePeerAddressOtherMethodsAre405) {
    std::atomic<int> calls{0};
    std::mutex mu;  // the handler runs on the server's thread
    std::string remote, method;
    Started s(test_config(), [&](const sh::Request& q) {
        ++calls;
        std::lock_guard lk(mu);
        remote = q.remote;
        method = q.method;
        return demo_handler(q);
    });
    th::Conn c(s.port());
    ASSERT_TRUE(c.send("PUT /hello HTTP/1.1\r\nHost: x\r\nContent-Length: 3\r\n\r\nabc"));
    auto r = c.read_response();
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 405);
    EXPECT_EQ(r->header("allow"), "GET, HEAD, POST");
    EXPECT_EQ(calls.load(), 0);
    ASSERT_TRUE(c.send("POST /hello HTTP/1.1\r\nHost: x\r\nContent-Length: 3\r\n\r\nabc"));
    auto rp = c.read_response();
    ASSERT_TRUE(rp);
    EXPECT_EQ(calls.load(), 1);
    {
        std::lock_guard lk(mu);
        EXPECT_EQ(method, "POST");
        EXPECT_EQ(remote, "127.0.0.1");
    }
    // The request was well-formed: the connection stays usable.
    ASSERT_TRUE(c.send(th::get_request("/hello")));
    auto r2 = c.read_response();
    ASSERT_TRUE(r2);
    EXPECT_EQ(r2->status, 200);
    for (const char* m : {"PATCH", "DELETE", "OPTIONS"}) {
        auto x = th::fetch(s.port(), "/hello", m);
        ASSERT_TRUE(x) << m;
        EXPECT_EQ(x->status, 405) << m;
    }
    EXPECT_GE(s.server.stats().bad_requests, 4u);
}

TEST(HttpServer, QueryIsSplitFromPath) {
    Started s;
    auto r = th::fetch(s.port(), "/echo?t=123&a=b");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->body, "GET|/echo|t=123&a=b");
    auto r2 = th::fetch(s.port(), "/echo");
    ASSERT_TRUE(r2);
    EXPECT_EQ(r2->body, "GET|/echo|");
    auto r3 = th::fetch(s.port(), "/echo?");
    ASSERT_TRUE(r3);
    EXPECT_EQ(r3->body, "GET|/echo|");
}

TEST(HttpServer, KeepAliveServesSeveralRequestsOnOneSocket) {
    Started s;
    th::Conn c(s.port());
    for (int i = 0; i < 3; ++i) {
        ASSERT_TRUE(c.send(th::get_request("/echo?i=" + std::to_string(i))));
        auto r = c.read_response();
        ASSERT_TRUE(r) << i;
        EXPECT_EQ(r->body, "GET|/echo|i=" + std::to_string(i));
        EXPECT_NE(r->header("connection"), "close");
    }
    EXPECT_EQ(s.server.stats().connections_accepted, 1u);
    EXPECT_EQ(s.server.stats().requests, 3u);
}

TEST(HttpServer, PipelinedRequestsAnsweredInOrder) {
    Started s;
    th::Conn c(s.port());
    ASSERT_TRUE(c.send(th::get_request("/echo?a") + th::get_request("/echo?b")));
    auto a = c.read_response();
    auto b = c.read_response();
    ASSERT_TRUE(a && b);
    EXPECT_EQ(a->body, "GET|/echo|a");
    EXPECT_EQ(b->body, "GET|/echo|b");
}

TEST(HttpServer, Http10WithoutKeepAliveIsClosed) {
    Started s;
    th::Conn c(s.port());
    ASSERT_TRUE(c.send("GET /hello HTTP/1.0\r\n\r\n"));
    expect_final_answer(c, 200);
}

TEST(HttpServer, OversizeHeaderIs431AndClosed) {
    Started s;  // max_request_bytes 8192
    th::Conn c(s.port());
    std::string req = "GET /hello HTTP/1.1\r\nHost: x\r\nX-Big: " + std::string(20000, 'a') + "\r\n\r\n";
    c.send(req);  // the server may stop reading midway: ignore a short send
    expect_final_answer(c, 431);
    EXPECT_GE(s.server.stats().bad_requests, 1u);
}

TEST(HttpServer, OversizeBodyIs413AndClosed) {
    Started s;
    th::Conn c(s.port());
    const std::string body(20000, 'b');
    c.send("GET /hello HTTP/1.1\r\nHost: x\r\nContent-Length: " + std::to_string(body.size()) + "\r\n\r\n" + body);
    expect_final_answer(c, 413);
}

TEST(HttpServer, HeaderPlusBodyShareTheLimit) {
    sh::ServerConfig cfg = test_config();
    cfg.max_request_bytes = 1024;
    Started s(cfg);
    {   // small body: fine
        th::Conn c(s.port());
        c.send("GET /hello HTTP/1.1\r\nHost: x\r\nContent-Length: 10\r\n\r\n0123456789");
        auto r = c.read_response();
        ASSERT_TRUE(r);
        EXPECT_EQ(r->status, 200);
    }
    {   // header ~60 bytes + body 1000 > 1024
        th::Conn c(s.port());
        c.send("GET /hello HTTP/1.1\r\nHost: x\r\nContent-Length: 1000\r\n\r\n" + std::string(1000, 'z'));
        auto r = c.read_response();
        ASSERT_TRUE(r);
        EXPECT_EQ(r->status, 413);
    }
    {   // chunked body over the limit
        th::Conn c(s.port());
        c.send("GET /hello HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked\r\n\r\n3e8\r\n" +
               std::string(1000, 'z') + "\r\n0\r\n\r\n");
        expect_final_answer(c, 413);
    }
}

TEST(HttpServer, MalformedRequestIs400AndClosed) {
    Started s;
    for (const std::string& bad : {std::string("GARBAGE\r\n\r\n"), std::string("GET /x HTTP/9\r\n\r\n"),
                                  std::string("GET /x HTTP/1.1\r\nBad Header\r\n\r\n")}) {
        th::Conn c(s.port());
        ASSERT_TRUE(c.send(bad));
        expect_final_answer(c, 400, bad);
    }
}

TEST(HttpServer, TargetMustStartWithSlash) {
    Started s;
    th::Conn c(s.port());
    ASSERT_TRUE(c.send("GET http://example.com/hello HTTP/1.1\r\nHost: x\r\n\r\n"));
    expect_final_answer(c, 400);
}

TEST(HttpServer, HandlerExceptionIs500WithoutDetails) {
    Started s;
    auto r = th::fetch(s.port(), "/throw");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 500);
    EXPECT_EQ(r->body.find("secret"), std::string::npos);
    // Still serving.
    expect_still_serving(s);
}

TEST(HttpServer, SlowlorisIsDroppedAtRequestTimeout) {
    sh::ServerConfig cfg = test_config();
    cfg.request_timeout = 300ms;
    Started s(cfg);
    th::Conn c(s.port());
    ASSERT_TRUE(c.ok());
    const std::string req = "GET /hello HTTP/1.1\r\nHost: x\r\nX-Slow: " + std::string(200, 's') + "\r\n\r\n";
    const auto t0 = Clock::now();
    bool dropped = false;
    // One byte per 50 ms: the whole request would need > 10 s.
    for (std::size_t i = 0; i < req.size() && Clock::now() - t0 < 5s; ++i) {
        if (!c.send(req.substr(i, 1))) {
            dropped = true;
            break;
        }
        const int n = c.read_some(50ms);
        if (n == 0 || n == -2) {
            dropped = true;
            break;
        }
        ASSERT_EQ(n, -1) << "no response expected to an incomplete request";
    }
    const auto elapsed = Clock::now() - t0;
    EXPECT_TRUE(dropped);
    EXPECT_LT(elapsed, 3s);   // dropped near 300 ms, not after the whole trickle
    EXPECT_GE(elapsed, 250ms);
    EXPECT_TRUE(eventually([&] { return s.server.stats().timeouts >= 1; }));
    expect_still_serving(s);
}

TEST(HttpServer, SilentConnectionTimesOut) {
    sh::ServerConfig cfg = test_config();
    cfg.request_timeout = 200ms;
    Started s(cfg);
    th::Conn c(s.port());
    EXPECT_TRUE(c.closed_by_peer(3000ms));
    EXPECT_TRUE(eventually([&] { return s.server.stats().timeouts >= 1; }));
    EXPECT_TRUE(eventually([&] { return s.server.stats().connections_open == 0; }));
}

TEST(HttpServer, IdleKeepAliveConnectionIsClosed) {
    sh::ServerConfig cfg = test_config();
    cfg.keepalive_timeout = 200ms;
    Started s(cfg);
    th::Conn c(s.port());
    ASSERT_TRUE(c.send(th::get_request("/hello")));
    ASSERT_TRUE(c.read_response());
    EXPECT_TRUE(c.closed_by_peer(3000ms));
    EXPECT_TRUE(eventually([&] { return s.server.stats().connections_open == 0; }));
}

TEST(HttpServer, KeepAliveIdleUsesKeepaliveTimeoutNotRequestTimeout) {
    sh::ServerConfig cfg = test_config();
    cfg.request_timeout = 200ms;
    cfg.keepalive_timeout = 5000ms;
    Started s(cfg);
    th::Conn c(s.port());
    ASSERT_TRUE(c.send(th::get_request("/hello")));
    ASSERT_TRUE(c.read_response());
    EXPECT_EQ(c.read_some(600ms), -1);  // idle for 3x request_timeout: still open
    ASSERT_TRUE(c.send(th::get_request("/hello")));
    auto r = c.read_response();
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 200);
    EXPECT_EQ(s.server.stats().timeouts, 0u);
}

TEST(HttpServer, ClientThatDoesNotReadIsDroppedAtWriteTimeout) {
    sh::ServerConfig cfg = test_config();
    cfg.write_timeout = 300ms;
    const std::string big(32u << 20, 'x');  // far more than the socket buffers hold
    Started s(cfg, [&](const sh::Request& q) {
        if (q.path != "/big") return demo_handler(q);
        sh::Response r;
        r.body = big;
        return r;
    });
    th::Conn c(s.port());
    ASSERT_TRUE(c.send(th::get_request("/big")));  // ... and never read
    EXPECT_TRUE(eventually([&] { return s.server.stats().timeouts >= 1; }, 5000ms));
    EXPECT_TRUE(eventually([&] { return s.server.stats().connections_open == 0; }));
    expect_still_serving(s);
}

TEST(HttpServer, ConnectionCapRefusesWith503AndRecovers) {
    sh::ServerConfig cfg = test_config();
    cfg.max_connections = 2;
    cfg.evict_min_wait = 60s;  // nobody waits long enough to make room: the newcomer is refused
    Started s(cfg);
    std::vector<th::Conn> held;
    for (int i = 0; i < 2; ++i) {
        held.emplace_back(s.port());
        ASSERT_TRUE(held.back().send(th::get_request("/hello")));
        ASSERT_TRUE(held.back().read_response()) << i;  // accepted and served
    }
    ASSERT_TRUE(eventually([&] { return s.server.stats().connections_open == 2; }));

    th::Conn extra(s.port());
    ASSERT_TRUE(extra.ok());  // the kernel accepts; the server answers 503 and closes
    auto r = extra.read_response();
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 503);
    EXPECT_EQ(r->header("connection"), "close");
    EXPECT_TRUE(extra.closed_by_peer());
    EXPECT_EQ(s.server.stats().connections_refused, 1u);

    // The held connections still work.
    ASSERT_TRUE(held[0].send(th::get_request("/hello")));
    ASSERT_TRUE(held[0].read_response());

    held.clear();
    ASSERT_TRUE(eventually([&] { return s.server.stats().connections_open == 0; }));
    expect_still_serving(s);
}

// Slowloris holding every slot: a newcomer takes the place of the connection
// that has waited longest for its request, once that wait is evict_min_wait.
TEST(HttpServer, AtTheCapTheLongestWaitingClientMakesRoomForANewcomer) {
    sh::ServerConfig cfg = test_config();
    cfg.max_connections = 2;
    cfg.evict_min_wait = 300ms;
    Started s(cfg);
    th::Conn oldest(s.port());
    ASSERT_TRUE(oldest.send("GET /hello HTTP/1.1\r\nHo"));  // a request that never completes
    ASSERT_TRUE(eventually([&] { return s.server.stats().connections_open == 1; }));
    std::this_thread::sleep_for(400ms);  // longer than evict_min_wait
    th::Conn younger(s.port());
    ASSERT_TRUE(younger.send("GET /hello HTTP/1.1\r\nHo"));
    ASSERT_TRUE(eventually([&] { return s.server.stats().connections_open == 2; }));

    auto r = th::fetch(s.port(), "/hello");  // at the cap
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 200);
    EXPECT_EQ(r->body, "hello");
    EXPECT_TRUE(oldest.closed_by_peer()) << "the longest-waiting connection makes room";
    const auto st = s.server.stats();
    EXPECT_EQ(st.connections_evicted, 1u);
    EXPECT_EQ(st.connections_refused, 0u);

    // The younger one was left alone: its request completes and is answered.
    ASSERT_TRUE(younger.send("st: x\r\n\r\n"));
    auto y = younger.read_response();
    ASSERT_TRUE(y);
    EXPECT_EQ(y->status, 200);
    EXPECT_EQ(y->body, "hello");
}

// A kept-alive connection idle between requests is waiting for its next
// request too (ConnectionCapRefusesWith503AndRecovers: not long enough -> 503).
TEST(HttpServer, AnIdleKeepAliveConnectionIsEvictedOnlyAfterTheMinimumWait) {
    sh::ServerConfig cfg = test_config();
    cfg.max_connections = 1;
    cfg.evict_min_wait = 300ms;
    Started s(cfg);
    th::Conn idle(s.port());
    ASSERT_TRUE(idle.send(th::get_request("/hello")));
    ASSERT_TRUE(idle.read_response());
    std::this_thread::sleep_for(400ms);
    auto r = th::fetch(s.port(), "/hello");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 200);
    EXPECT_TRUE(idle.closed_by_peer());
    EXPECT_EQ(s.server.stats().connections_evicted, 1u);
}

// The wait that earns eviction is read from the injected clock: with a fake one
// the minimum wait passes without sleeping, and not before the clock says so.
TEST(HttpServer, EvictionWaitIsMeasuredOnTheInjectedClock) {
    auto clock = std::make_shared<seamtrack::FakeClock>();
    sh::ServerConfig cfg = test_config();
    cfg.max_connections = 1;
    cfg.evict_min_wait = 60s;  // never passes in real time during this test
    Started s(cfg, demo_handler, clock);
    th::Conn idle(s.port());
    ASSERT_TRUE(idle.send(th::get_request("/hello")));
    ASSERT_TRUE(idle.read_response());

    auto early = th::fetch(s.port(), "/hello");  // 0 s waited on the clock: refused
    ASSERT_TRUE(early);
    EXPECT_EQ(early->status, 503);

    clock->advance(61s);
    auto r = th::fetch(s.port(), "/hello");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 200);
    EXPECT_TRUE(idle.closed_by_peer());
    EXPECT_EQ(s.server.stats().connections_evicted, 1u);
    EXPECT_EQ(s.server.stats().connections_refused, 1u);
}

TEST(HttpServer, StopWithIdleConnectionsReturnsQuickly) {
    sh::ServerConfig cfg = test_config();  // keepalive 15 s, request 5 s
    auto s = std::make_unique<Started>(cfg);
    std::vector<th::Conn> conns;
    for (int i = 0; i < 3; ++i) conns.emplace_back(s->port());
    ASSERT_TRUE(conns[0].send(th::get_request("/hello")));
    ASSERT_TRUE(conns[0].read_response());
    ASSERT_TRUE(eventually([&] { return s->server.stats().connections_open == 3; }));
    const auto t0 = Clock::now();
    s->server.stop();
    EXPECT_LT(Clock::now() - t0, 2s);  // not the 15 s keep-alive or 5 s request timeout
    for (auto& c : conns) EXPECT_TRUE(c.closed_by_peer(1000ms));
    s->server.stop();  // idempotent
    s.reset();         // destructor after stop
}

TEST(HttpServer, StopWithoutStartAndDestructorAreSafe) {
    sh::HttpServer a(test_config(), demo_handler);
    a.stop();
    a.stop();
    {
        sh::HttpServer b(test_config(), demo_handler);
        b.start();
    }  // destructor stops
}

TEST(HttpServer, StartOnPortInUseThrowsNamingHostPort) {
    Started a;
    sh::ServerConfig cfg = test_config();
    cfg.port = a.port();
    sh::HttpServer b(cfg, demo_handler);
    try {
        b.start();
        FAIL() << "start() on a port in use must throw";
    } catch (const std::system_error& e) {
        const std::string what = e.what();
        EXPECT_NE(what.find("127.0.0.1:" + std::to_string(a.port())), std::string::npos) << what;
        EXPECT_EQ(e.code(), std::errc::address_in_use) << what;
    }
    // The first server is unaffected.
    auto r = th::fetch(a.port(), "/hello");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 200);
}

TEST(HttpServer, BadHostThrows) {
    sh::ServerConfig cfg = test_config();
    cfg.host = "not-an-ip";
    sh::HttpServer b(cfg, demo_handler);
    EXPECT_THROW(b.start(), std::system_error);
}

TEST(HttpServer, StatsCountAcceptedAndRequests) {
    Started s;
    for (int i = 0; i < 3; ++i) ASSERT_TRUE(th::fetch(s.port(), "/hello"));
    const auto st = s.server.stats();
    EXPECT_EQ(st.connections_accepted, 3u);
    EXPECT_EQ(st.requests, 3u);
    EXPECT_EQ(st.bad_requests, 0u);
    EXPECT_EQ(st.connections_refused, 0u);
}

TEST(HttpServer, ManyClientsInParallel) {
    Started s;
    std::atomic<int> ok{0};
    std::vector<std::thread> ts;
    for (int t = 0; t < 4; ++t) {
        ts.emplace_back([&, t] {
            th::Conn c(s.port());
            for (int i = 0; i < 20; ++i) {
                if (!c.send(th::get_request("/echo?" + std::to_string(t * 100 + i)))) return;
                auto r = c.read_response();
                if (r && r->body == "GET|/echo|" + std::to_string(t * 100 + i)) ++ok;
            }
        });
    }
    for (auto& t : ts) t.join();
    EXPECT_EQ(ok.load(), 80);
}

}  // namespace
