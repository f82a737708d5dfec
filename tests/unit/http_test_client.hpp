// A tiny blocking HTTP test client on plain POSIX sockets (no Beast in tests:
// compile time). Every call is bounded by a timeout; nothing here loops forever.
#pragma once

#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdint>
#include <cstring>
#include <map>
#include <optional>
#include <string>
#include <string_view>

#include "tests/support/loopback.hpp"

namespace seamtrack::test::http {

using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

struct ParsedResponse {
    int status = 0;
    std::string reason;
    std::map<std::string, std::string> headers;  // lower-case names
    std::string body;

    std::string header(const std::string& lower_name) const {
        auto it = headers.find(lower_name);
        return it == headers.end() ? std::string() : it->second;
    }
    bool has(const std::string& lower_name) const { return headers.count(lower_name) != 0; }
};

inline std::string lower(std::string s) {
    std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    return s;
}

// One TCP connection to 127.0.0.1:port.
class Conn {
public:
    Conn() = default;
    explicit Conn(std::uint16_t port, milliseconds timeout = milliseconds(2000)) { connect(port, timeout); }
    ~Conn() { close(); }
    Conn(const Conn&) = delete;
    Conn& operator=(const Conn&) = delete;
    Conn(Conn&& o) noexcept : fd_(o.fd_), buf_(std::move(o.buf_)) { o.fd_ = -1; }
    Conn& operator=(Conn&& o) noexcept {
        if (this != &o) {
            close();
            fd_ = o.fd_;
            buf_ = std::move(o.buf_);
            o.fd_ = -1;
        }
        return *this;
    }

    bool connect(std::uint16_t port, milliseconds timeout = milliseconds(2000)) {
        close();
        fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
        if (fd_ < 0) return false;
        timeval tv{};
        tv.tv_sec = static_cast<time_t>(timeout.count() / 1000);
        tv.tv_usec = static_cast<suseconds_t>((timeout.count() % 1000) * 1000);
        ::setsockopt(fd_, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof tv);
        int one = 1;
        ::setsockopt(fd_, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
        if (!seamtrack::test::connect_loopback(fd_, port)) {
            close();
            return false;
        }
        return true;
    }
    bool ok() const { return fd_ >= 0; }
    int fd() const { return fd_; }

    void close() {
        if (fd_ >= 0) ::close(fd_);
        fd_ = -1;
        buf_.clear();
    }

    bool send(std::string_view data) {
        while (!data.empty()) {
            const ssize_t n = ::send(fd_, data.data(), data.size(), MSG_NOSIGNAL);
            if (n < 0 && errno == EINTR) continue;
            if (n <= 0) return false;
            data.remove_prefix(static_cast<std::size_t>(n));
        }
        return true;
    }

    // Reads more bytes into the buffer. >0 bytes read, 0 = orderly EOF,
    // -1 = timeout, -2 = error (e.g. reset).
    int read_some(milliseconds timeout) {
        pollfd p{fd_, POLLIN, 0};
        const int r = ::poll(&p, 1, static_cast<int>(timeout.count()));
        if (r == 0) return -1;
        if (r < 0) return -2;
        char tmp[4096];
        const ssize_t n = ::recv(fd_, tmp, sizeof tmp, 0);
        if (n < 0) return -2;
        buf_.append(tmp, static_cast<std::size_t>(n));
        return static_cast<int>(n);
    }

    // Reads one response (Content-Length framing; HEAD: no body). nullopt on
    // timeout / EOF before a full response.
    std::optional<ParsedResponse> read_response(bool head_request = false,
                                                milliseconds timeout = milliseconds(3000)) {
        const auto deadline = Clock::now() + timeout;
        std::size_t hdr_end;
        while ((hdr_end = buf_.find("\r\n\r\n")) == std::string::npos) {
            if (!more(deadline)) return std::nullopt;
        }
        ParsedResponse r;
        const std::string head = buf_.substr(0, hdr_end);
        std::size_t line_end = head.find("\r\n");
        const std::string status_line = head.substr(0, line_end);
        // "HTTP/1.1 200 OK"
        const auto sp1 = status_line.find(' ');
        if (sp1 == std::string::npos) return std::nullopt;
        r.status = std::atoi(status_line.c_str() + sp1 + 1);
        const auto sp2 = status_line.find(' ', sp1 + 1);
        if (sp2 != std::string::npos) r.reason = status_line.substr(sp2 + 1);
        std::size_t pos = line_end == std::string::npos ? head.size() : line_end + 2;
        while (pos < head.size()) {
            auto e = head.find("\r\n", pos);
            if (e == std::string::npos) e = head.size();
            const std::string line = head.substr(pos, e - pos);
            const auto colon = line.find(':');
            if (colon != std::string::npos) {
                std::string v = line.substr(colon + 1);
                while (!v.empty() && v.front() == ' ') v.erase(v.begin());
                r.headers[lower(line.substr(0, colon))] = v;
            }
            pos = e + 2;
        }
        buf_.erase(0, hdr_end + 4);
        std::size_t len = 0;
        if (!head_request && r.has("content-length")) len = std::stoul(r.header("content-length"));
        while (buf_.size() < len) {
            if (!more(deadline)) return std::nullopt;
        }
        r.body = buf_.substr(0, len);
        buf_.erase(0, len);
        return r;
    }

    // True when the peer closes (EOF or reset) within the timeout; discards data.
    bool closed_by_peer(milliseconds timeout = milliseconds(2000)) {
        const auto deadline = Clock::now() + timeout;
        for (;;) {
            const auto left = std::chrono::duration_cast<milliseconds>(deadline - Clock::now());
            if (left.count() <= 0) return false;
            const int n = read_some(left);
            if (n == 0 || n == -2) return true;
            if (n == -1) return false;
            buf_.clear();
        }
    }

    std::string& buffer() { return buf_; }

private:
    bool more(Clock::time_point deadline) {
        const auto left = std::chrono::duration_cast<milliseconds>(deadline - Clock::now());
        if (left.count() <= 0) return false;
        return read_some(left) > 0;
    }

    int fd_ = -1;
    std::string buf_;
};

inline std::string get_request(const std::string& target, const std::string& method = "GET",
                               bool close = false) {
    std::string r = method + " " + target + " HTTP/1.1\r\nHost: 127.0.0.1\r\n";
    if (close) r += "Connection: close\r\n";
    r += "\r\n";
    return r;
}

// One request on a fresh connection.
inline std::optional<ParsedResponse> fetch(std::uint16_t port, const std::string& target,
                                           const std::string& method = "GET") {
    Conn c(port);
    if (!c.ok() || !c.send(get_request(target, method, true))) return std::nullopt;
    return c.read_response(method == "HEAD");
}

}  // namespace seamtrack::test::http
