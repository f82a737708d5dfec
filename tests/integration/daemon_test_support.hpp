// Helpers for tests that run seamtrackd (or a camera) as a real child process
// and talk to it as a PLC and a browser would: on 127.0.0.1 only, every wait
// bounded in time, every child killed and reaped even when a test fails.
#pragma once

#include <modbus/modbus.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <optional>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <system_error>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "protocol/register_map.hpp"
#include "../sanitizer_build.hpp"
#include "../unit/http_test_client.hpp"
#include "tests/support/loopback.hpp"
#include "tests/support/modbus_client.hpp"
#include "tests/support/run_command.hpp"
#include "tests/support/wait_until.hpp"

namespace seamtrack::test {

using namespace std::chrono_literals;
namespace fs = std::filesystem;

inline std::string bin_dir() { return SEAMTRACK_BIN_DIR; }
inline std::string source_dir() { return SEAMTRACK_SOURCE_DIR; }

// A port nobody listens on right now (bound once to port 0, then released),
// never one this process has handed out before: the kernel may give the same
// ephemeral port to two binds in a row once the first is released, and a daemon
// told to use one port for both Modbus and HTTP refuses to start (seen in CI).
inline std::uint16_t free_port() {
    static std::set<std::uint16_t> handed_out;
    for (int attempt = 0; attempt < 100; ++attempt) {
        const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
        if (fd < 0) continue;
        sockaddr_in a = loopback_address(0);
        socklen_t len = sizeof a;
        const bool ok = ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0 &&
                        ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) == 0;
        ::close(fd);
        if (ok && handed_out.insert(ntohs(a.sin_port)).second) return ntohs(a.sin_port);
    }
    throw std::runtime_error("free_port: no fresh loopback port in 100 binds");
}

// tests/support/wait_until.hpp, polling every 20 ms (HTTP and Modbus requests to a child).
inline bool wait_for(const std::function<bool()>& pred, std::chrono::milliseconds timeout,
                     std::chrono::milliseconds step = 20ms) {
    return wait_until(pred, timeout, step);
}

// A child process with stdout+stderr to a log file; killed (SIGKILL) and reaped
// by the destructor if still running.
class ChildProcess {
public:
    ChildProcess() = default;
    ChildProcess(const std::vector<std::string>& argv, const std::string& log_path) { start(argv, log_path); }
    ~ChildProcess() { kill_now(); }
    ChildProcess(const ChildProcess&) = delete;
    ChildProcess& operator=(const ChildProcess&) = delete;

    void start(const std::vector<std::string>& argv, const std::string& log_path) {
        log_ = log_path;
        pid_ = ::fork();
        if (pid_ == 0) {
            const int fd = ::open(log_path.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
            if (fd >= 0) {
                ::dup2(fd, 1);
                ::dup2(fd, 2);
            }
            std::vector<char*> args;
            for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
            args.push_back(nullptr);
            ::execvp(args[0], args.data());
            ::_exit(127);
        }
    }
    pid_t pid() const { return pid_; }
    bool running() {
        if (pid_ <= 0) return false;
        int st = 0;
        const pid_t r = ::waitpid(pid_, &st, WNOHANG);
        if (r == pid_) {
            status_ = st;
            pid_ = -1;
            return false;
        }
        return true;
    }
    // Sends `sig` (0: none) and waits up to `timeout` for the exit; the wait status, or nullopt on timeout.
    std::optional<int> stop(int sig, std::chrono::milliseconds timeout) {
        if (pid_ <= 0) return status_;
        if (sig != 0) ::kill(pid_, sig);  // 0: only wait
        const auto end = std::chrono::steady_clock::now() + timeout;
        while (std::chrono::steady_clock::now() < end) {
            int st = 0;
            if (::waitpid(pid_, &st, WNOHANG) == pid_) {
                pid_ = -1;
                status_ = st;
                return st;
            }
            std::this_thread::sleep_for(10ms);
        }
        return std::nullopt;
    }
    void kill_now() {
        if (pid_ > 0) {
            ::kill(pid_, SIGKILL);
            int st = 0;
            ::waitpid(pid_, &st, 0);
            pid_ = -1;
        }
    }
    std::string log() const {
        std::ifstream in(log_);
        std::stringstream ss;
        ss << in.rdbuf();
        return ss.str();
    }

private:
    pid_t pid_ = -1;
    std::optional<int> status_;
    std::string log_;
};

// A mock PLC (tests/support/modbus_client.hpp) with a 1 s response timeout.
class MockPlc : public ModbusClient {
public:
    explicit MockPlc(std::uint16_t port) : ModbusClient(port, 1s) {}
};

inline std::int32_t i32(const std::vector<std::uint16_t>& r, int addr) {
    return static_cast<std::int32_t>((static_cast<std::uint32_t>(r[addr]) << 16) | r[addr + 1]);
}
inline std::uint32_t u32(const std::vector<std::uint16_t>& r, int addr) {
    return (static_cast<std::uint32_t>(r[addr]) << 16) | r[addr + 1];
}
inline bool bit(const std::vector<std::uint16_t>& r, std::uint16_t mask) { return (r[protocol::reg::status] & mask) != 0; }

// One sample of the Prometheus text format: the value on the line
// "series value", series written exactly as the exposition prints it
// ("name" or "name{label=\"v\"}"); NaN when there is no such line.
inline double metric(const std::string& text, const std::string& series) {
    std::size_t pos = 0;
    while (pos < text.size()) {
        std::size_t eol = text.find('\n', pos);
        if (eol == std::string::npos) eol = text.size();
        if (text.compare(pos, series.size(), series) == 0 && pos + series.size() < eol && text[pos + series.size()] == ' ')
            return std::strtod(text.c_str() + pos + series.size() + 1, nullptr);
        pos = eol + 1;
    }
    return std::nan("");
}

// The same, from a fresh GET /metrics of seamtrackd on 127.0.0.1:http_port; NaN when that fails.
inline double metric(std::uint16_t http_port, const std::string& series) {
    const auto r = http::fetch(http_port, "/metrics");
    return r && r->status == 200 ? metric(r->body, series) : std::nan("");
}

// GET /status, parsed; nullopt when the request fails (a JSON parse error gives a discarded value).
inline std::optional<nlohmann::json> fetch_status(std::uint16_t http_port) {
    const auto r = http::fetch(http_port, "/status");
    if (!r || r->status != 200) return std::nullopt;
    return nlohmann::json::parse(r->body, nullptr, false);
}

// The folders temp_dir() made, removed with everything in them when the test binary exits
// (not at the end of the test: its failure messages may still read a daemon's log there).
inline std::vector<std::string>& temp_dirs_made() {
    struct Made {
        std::vector<std::string> dirs;
        ~Made() {
            std::error_code ec;
            for (const std::string& d : dirs) fs::remove_all(d, ec);
        }
    };
    static Made made;
    return made.dirs;
}

inline std::string temp_dir(const std::string& name) {
    const fs::path d = fs::temp_directory_path() / ("seamtrack-" + name + "-" + std::to_string(::getpid()));
    fs::remove_all(d);
    fs::create_directories(d);
    temp_dirs_made().push_back(d.string());
    return d.string();
}
inline void write_file(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

// Where tests leave files worth keeping (screenshots, fetched metrics).
inline std::string artifact_dir() {
    const fs::path d = fs::path(bin_dir()) / ".." / "test-artifacts";
    fs::create_directories(d);
    return fs::weakly_canonical(d).string();
}

// The simulated camera on a still scene whose truth is known: straight lines,
// pitch 0, no sway, so at every row the calibration line is at -17.000 mm and
// the groove at -17 + 35 = +18.000 mm. Sections may be appended to it.
inline const char* const kStillSceneYaml = R"(camera:
  source: sim
simulation:
  frame_rate_hz: 30
  ring_frames: 16
  wobble_mm: 0
  line_spacing_mm: 35
  calibration_x_mm: -17
  seed: 11
geometry: { focal_px: 1700, cx: 383.5, cy: 287.5, height_mm: 260, pitch_deg: 0, width: 768, height: 576 }
engine:
  expected_spacing_mm: 35
)";

// seamtrackd as a child on free ports, with a config file written from `yaml`.
struct Daemon {
    std::uint16_t modbus_port = free_port();
    std::uint16_t http_port = free_port();
    std::string dir;
    ChildProcess proc;

    Daemon(const std::string& name, const std::string& yaml, const std::vector<std::string>& extra = {}) {
        dir = temp_dir(name);
        write_file(dir + "/seamtrack.yaml", yaml);
        std::vector<std::string> argv{bin_dir() + "/seamtrackd", "--config", dir + "/seamtrack.yaml",
                                      "--modbus-listen", "127.0.0.1:" + std::to_string(modbus_port),
                                      "--http-listen", "127.0.0.1:" + std::to_string(http_port)};
        argv.insert(argv.end(), extra.begin(), extra.end());
        proc.start(argv, dir + "/seamtrackd.log");
    }
    std::optional<test::http::ParsedResponse> get(const std::string& target) {
        return test::http::fetch(http_port, target);
    }
    bool wait_http(std::chrono::milliseconds timeout) {
        return wait_for([&] { return proc.running() && get("/healthz").has_value(); }, timeout, 50ms);
    }
};

// The daemon serving HTTP (20 s), `plc` connected to its Modbus port (5 s) and reading a
// valid result (20 s); fatal failure otherwise.
inline void wait_valid_result(Daemon& d, MockPlc& plc) {
    ASSERT_TRUE(d.wait_http(20s)) << d.proc.log();
    ASSERT_TRUE(wait_for([&] { return plc.connect(); }, 5s));
    ASSERT_TRUE(wait_for([&] { auto r = plc.read_all(); return r && bit(*r, protocol::status_bit::valid); }, 20s, 50ms))
        << d.proc.log();
}

// Removes a folder tree on every exit path.
struct RemoveOnExit {
    std::string dir;
    ~RemoveOnExit() {
        std::error_code ec;
        if (!dir.empty()) fs::remove_all(dir, ec);
    }
};

// The median (upper middle) and the largest value; NaN for none.
inline double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.empty() ? NAN : v[v.size() / 2];
}
inline double max_of(const std::vector<double>& v) { return v.empty() ? NAN : *std::max_element(v.begin(), v.end()); }

}  // namespace seamtrack::test
