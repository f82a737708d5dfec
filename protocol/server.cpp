#include "protocol/server.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <stdexcept>
#include <system_error>

#include "protocol/request_handler.hpp"

namespace protocol {

struct Server::Connection {
    int fd = -1;
    std::vector<std::uint8_t> in;
    std::vector<std::uint8_t> out;
    std::size_t out_offset = 0;
    ConnectionTiming timing;
    bool dead = false;
    [[nodiscard]] std::size_t pending() const { return out.size() - out_offset; }
};

namespace {

std::uint32_t parse_ipv4(const std::string& text) {
    in_addr a{};
    if (::inet_pton(AF_INET, text.c_str(), &a) != 1)
        throw std::invalid_argument("protocol::Server: not an IPv4 address: " + text);
    return a.s_addr;
}

[[noreturn]] void throw_errno(const char* what) { throw std::system_error(errno, std::generic_category(), what); }

}  // namespace

Server::Server(ServerConfig config, std::shared_ptr<const Clock> clock)
    : config_(std::move(config)), clock_(std::move(clock)) {
    if (!clock_) throw std::invalid_argument("protocol::Server: null clock");
    if (config_.max_connections < 1) throw std::invalid_argument("protocol::Server: max_connections < 1");
    for (const auto& a : config_.allowed_clients) allowed_.push_back(parse_ipv4(a));
    command_state_.enable = config_.initial_enable;
}

Server::~Server() { stop(); }

void Server::set_command_callback(CommandCallback cb) {
    std::lock_guard lock(lifecycle_mutex_);
    if (running_) throw std::logic_error("protocol::Server: set_command_callback after start()");
    callback_ = std::move(cb);
}

void Server::start() {
    std::lock_guard lock(lifecycle_mutex_);
    if (running_) throw std::logic_error("protocol::Server: already running");
    const std::uint32_t bind_ip = parse_ipv4(config_.bind_address);

    int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    if (fd < 0) throw_errno("socket");
    const int one = 1;
    ::setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    sockaddr_in sa{};
    sa.sin_family = AF_INET;
    sa.sin_port = htons(config_.port);
    sa.sin_addr.s_addr = bind_ip;
    if (::bind(fd, reinterpret_cast<sockaddr*>(&sa), sizeof sa) != 0 || ::listen(fd, 128) != 0) {
        const int e = errno;
        ::close(fd);
        throw std::system_error(e, std::generic_category(),
                                "Modbus TCP bind/listen " + config_.bind_address + ":" + std::to_string(config_.port));
    }
    socklen_t sl = sizeof sa;
    ::getsockname(fd, reinterpret_cast<sockaddr*>(&sa), &sl);
    bound_port_ = ntohs(sa.sin_port);

    wake_fd_ = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
    if (wake_fd_ < 0) {
        const int e = errno;
        ::close(fd);
        throw std::system_error(e, std::generic_category(), "eventfd");
    }
    listen_fd_ = fd;

    HandlerConfig hc;
    hc.encode.stale_limit = config_.stale_limit;
    hc.encode.float_order = config_.float_word_order;
    hc.encode.heartbeat_epoch = clock_->now();
    hc.limits = config_.command_limits;
    hc.initial_commands.enable = config_.initial_enable;
    hc.initial_commands.plc_heartbeat_changed = hc.encode.heartbeat_epoch;
    handler_ = std::make_unique<RequestHandler>(hc, counters_);
    handler_->set_command_callback(callback_);
    {
        std::lock_guard cl(command_mutex_);
        command_state_ = handler_->command_state();
    }
    stop_requested_.store(false);
    thread_ = std::thread([this] { run(); });
    running_ = true;
}

void Server::stop() {
    std::lock_guard lock(lifecycle_mutex_);
    if (!running_) return;
    stop_requested_.store(true);
    const std::uint64_t one = 1;
    [[maybe_unused]] auto w = ::write(wake_fd_, &one, sizeof one);
    thread_.join();
    for (auto& c : connections_) ::close(c->fd);
    counters_.connections_open.store(0, std::memory_order_relaxed);
    connections_.clear();
    handler_.reset();
    ::close(listen_fd_);
    ::close(wake_fd_);
    listen_fd_ = wake_fd_ = -1;
    running_ = false;
}

bool Server::running() const {
    std::lock_guard lock(lifecycle_mutex_);
    return running_;
}

std::uint16_t Server::port() const {
    std::lock_guard lock(lifecycle_mutex_);
    return bound_port_;
}

void Server::publish(const Measurement& m) {
    std::lock_guard lock(snapshot_mutex_);
    latest_ = m;
}

void Server::clear_measurement() {
    std::lock_guard lock(snapshot_mutex_);
    latest_.reset();
}

CommandState Server::command_state() const {
    std::lock_guard lock(command_mutex_);
    return command_state_;
}

void Server::run() {
    std::vector<pollfd> pfds;
    const int timeout_ms = static_cast<int>(std::max<std::int64_t>(1, config_.housekeeping_interval.count()));
    while (!stop_requested_.load(std::memory_order_relaxed)) {
        pfds.clear();
        pfds.push_back({wake_fd_, POLLIN, 0});
        // After EMFILE/ENFILE skip one round instead of spinning on a readable listen socket.
        pfds.push_back({listen_fd_, static_cast<short>(accept_backoff_ ? 0 : POLLIN), 0});
        accept_backoff_ = false;
        for (const auto& c : connections_) {
            short ev = 0;
            if (c->pending() <= config_.max_pending_output) ev |= POLLIN;
            if (c->pending() > 0) ev |= POLLOUT;
            pfds.push_back({c->fd, ev, 0});
        }
        const int n = ::poll(pfds.data(), pfds.size(), timeout_ms);
        if (n < 0 && errno != EINTR) break;
        if (stop_requested_.load(std::memory_order_relaxed)) break;
        const SteadyTime now = clock_->now();

        for (std::size_t i = 0; n > 0 && i < connections_.size(); ++i) {
            Connection& c = *connections_[i];
            const short re = pfds[i + 2].revents;
            bool keep = true;
            if (re & (POLLIN | POLLHUP | POLLERR)) keep = service_input(c, now);
            if (keep && (re & POLLOUT)) keep = flush_output(c);
            if (re & POLLNVAL) keep = false;
            if (!keep) c.dead = true;
        }
        for (auto& cp : connections_) {
            if (cp->dead) continue;
            switch (check_timeouts(cp->timing, now, config_.timeouts)) {
                case TimeoutVerdict::kKeep: break;
                case TimeoutVerdict::kIdle:
                    Counters::inc(counters_.connections_closed_idle);
                    cp->dead = true;
                    break;
                case TimeoutVerdict::kByteTimeout:
                case TimeoutVerdict::kFrameTimeout:
                    Counters::inc(counters_.connections_closed_timeout);
                    cp->dead = true;
                    break;
            }
        }
        for (std::size_t i = connections_.size(); i-- > 0;)
            if (connections_[i]->dead) close_connection(i);
        if (n > 0 && (pfds[1].revents & POLLIN)) accept_new(now);
    }
}

void Server::close_connection(std::size_t index) {
    ::close(connections_[index]->fd);
    connections_.erase(connections_.begin() + static_cast<std::ptrdiff_t>(index));
    Counters::dec(counters_.connections_open);
}

void Server::accept_new(SteadyTime now) {
    for (int i = 0; i < 64; ++i) {
        sockaddr_in sa{};
        socklen_t sl = sizeof sa;
        const int fd = ::accept4(listen_fd_, reinterpret_cast<sockaddr*>(&sa), &sl, SOCK_NONBLOCK | SOCK_CLOEXEC);
        if (fd < 0) {
            if (errno == EINTR || errno == ECONNABORTED) continue;
            if (errno == EMFILE || errno == ENFILE || errno == ENOBUFS || errno == ENOMEM) accept_backoff_ = true;
            return;  // EAGAIN, or out of descriptors: try again next round
        }
        if (!allowed_.empty() &&
            std::find(allowed_.begin(), allowed_.end(), sa.sin_addr.s_addr) == allowed_.end()) {
            ::close(fd);
            Counters::inc(counters_.connections_refused);
            continue;
        }
        if (connections_.size() >= config_.max_connections) reap_closed(now);
        if (connections_.size() >= config_.max_connections) {
            std::vector<ConnectionTiming> timings;
            timings.reserve(connections_.size());
            for (const auto& c : connections_) timings.push_back(c->timing);
            const auto victim = choose_eviction(timings, now, config_.evict_min_idle);
            if (!victim) {
                ::close(fd);
                Counters::inc(counters_.connections_refused);
                continue;
            }
            close_connection(*victim);
            Counters::inc(counters_.connections_evicted);
        }
        const int one = 1;
        ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
        auto c = std::make_unique<Connection>();
        c->fd = fd;
        c->in.reserve(kMaxAduLength * 2);
        c->timing.last_request = now;
        c->timing.last_byte = now;
        connections_.push_back(std::move(c));
        Counters::inc(counters_.connections_accepted);
        Counters::inc(counters_.connections_open);
    }
}

// At the cap: before evicting or refusing anybody, drop connections whose peer
// has already gone (closed, reset) but whose EOF the main loop has not seen yet
// — typical during connect/disconnect storms. Pending requests are still served.
void Server::reap_closed(SteadyTime now) {
    std::vector<pollfd> pfds;
    pfds.reserve(connections_.size());
    for (const auto& c : connections_) pfds.push_back({c->fd, static_cast<short>(POLLIN | POLLRDHUP), 0});
    if (::poll(pfds.data(), pfds.size(), 0) <= 0) return;
    for (std::size_t i = connections_.size(); i-- > 0;) {
        const short re = pfds[i].revents;
        if (!(re & (POLLRDHUP | POLLHUP | POLLERR | POLLNVAL))) continue;
        Connection& c = *connections_[i];
        if ((re & POLLIN) && service_input(c, now)) {
            flush_output(c);
            Counters::inc(counters_.connections_closed_peer);
        }
        close_connection(i);
    }
}

bool Server::flush_output(Connection& c) {
    while (c.pending() > 0) {
        const ssize_t n = ::send(c.fd, c.out.data() + c.out_offset, c.pending(), MSG_NOSIGNAL);
        if (n > 0) {
            c.out_offset += static_cast<std::size_t>(n);
            Counters::inc(counters_.bytes_sent, static_cast<std::uint64_t>(n));
            continue;
        }
        if (n < 0 && errno == EINTR) continue;
        if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) break;
        Counters::inc(counters_.connections_closed_peer);
        return false;
    }
    if (c.pending() == 0) {
        c.out.clear();
        c.out_offset = 0;
    } else if (c.out_offset > std::size_t{16} * 1024) {
        c.out.erase(c.out.begin(), c.out.begin() + static_cast<std::ptrdiff_t>(c.out_offset));
        c.out_offset = 0;
    }
    return true;
}

bool Server::service_input(Connection& c, SteadyTime now) {
    std::uint8_t buf[4096];
    std::optional<Measurement> latest;
    for (int round = 0; round < 4; ++round) {
        const ssize_t n = ::recv(c.fd, buf, sizeof buf, 0);
        if (n == 0) {
            Counters::inc(counters_.connections_closed_peer);
            return false;
        }
        if (n < 0) {
            if (errno == EINTR) continue;
            if (errno == EAGAIN || errno == EWOULDBLOCK) break;
            Counters::inc(counters_.connections_closed_peer);
            return false;
        }
        Counters::inc(counters_.bytes_received, static_cast<std::uint64_t>(n));
        if (c.in.empty()) c.timing.frame_started = now;
        c.timing.last_byte = now;
        c.in.insert(c.in.end(), buf, buf + n);

        const FrameSplit split = split_frames(c.in, [&](std::span<const std::uint8_t> adu) {
            {
                std::lock_guard lock(snapshot_mutex_);
                latest = latest_;
            }
            const std::uint8_t fc = adu[kMbapHeaderLength];
            if (!handler_->handle(adu, latest, now, c.out)) return false;
            if (fc == 0x06 || fc == 0x10) {
                std::lock_guard lock(command_mutex_);
                command_state_ = handler_->command_state();
            }
            c.timing.last_request = now;
            return true;
        });
        if (split.invalid) {
            Counters::inc(counters_.frames_malformed);
            Counters::inc(counters_.connections_closed_malformed);
            return false;
        }
        if (split.stopped) {
            Counters::inc(counters_.connections_closed_malformed);
            return false;
        }
        if (split.consumed > 0) {
            c.in.erase(c.in.begin(), c.in.begin() + static_cast<std::ptrdiff_t>(split.consumed));
            c.timing.frame_started = now;
        }
        c.timing.partial = !c.in.empty();
        if (!flush_output(c)) return false;
        if (c.pending() > config_.max_pending_output) break;  // stop reading until the client reads
        if (static_cast<std::size_t>(n) < sizeof buf) break;
    }
    return true;
}

}  // namespace protocol
