// Soak test (CTest label `soak`): seamtrackd on the GigE path to a simulated
// camera in its own process (`seamtrack simcam`) at full rate (768x576, 100
// frames/s), under load for SEAMTRACK_SOAK_SECONDS (default 180):
//   - 16 mock PLCs (libmodbus, each its own thread and connection) read
//     registers 0..70 (the whole map) in one request at 100 Hz and check every reply;
//   - /metrics and /snapshot.jpg fetched every second;
//   - the camera process is SIGKILLed every 20..30 s and restarted 1.5..3 s
//     later, so the service loses and regains the camera again and again;
//   - resident anonymous memory (RssAnon) and the open file descriptors of seamtrackd sampled every second.
// At the end: frame accounting from /metrics and /status against the sequence
// register, then SIGTERM -> exit 0. One line per figure is printed ("soak: ...").
//
// Everything is bounded: every loop by time (a hard deadline) and every wait by
// a timeout; the children are killed by their destructors on any failure; only
// running aggregates are kept, so an 8 h run needs no more memory than 3 min.
#include <gtest/gtest.h>

#include <modbus/modbus.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <mutex>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "../integration/daemon_test_support.hpp"

using namespace seamtrack::test;
namespace reg = protocol::reg;
namespace sb = protocol::status_bit;
using Clock = std::chrono::steady_clock;

namespace {

// ------------------------------------------------------------------ settings
constexpr int kClients = 16;                      // = modbus.max_connections (default): the cap, exactly
constexpr auto kPollPeriod = 10ms;                // 100 Hz per client
constexpr double kFps = 100;                      // camera frame rate
constexpr int kStaleLimitMs = 200;                // modbus.stale_limit_ms (default), also read from reg 25
constexpr int kFrameTimeoutMs = 500;              // camera.frame_timeout_ms (default)
// A frame whose leader packet was already on its way (or in the socket buffer)
// when the camera process died is stamped when the service's stream thread
// takes it, a few ms after the kill: this much is allowed on top of the
// staleness limit before a valid bit while the camera is dead counts as stale-as-fresh.
constexpr int kInFlightAllowanceMs = 20;
// docs/operations.md: camera process dies -> "within ~0.5 s: camera_connected bit 0".
// frame_timeout_ms (500) + the 50 ms buffer wait + the 10 ms supervisor period + our 10 ms poll, rounded up.
constexpr int kDisconnectDetectBoundMs = kFrameTimeoutMs + 100;
constexpr int kHeartbeatGapBoundMs = 100;         // reg 6 must never stall longer
constexpr long kRssGrowthBoundKb = 1024;          // < 1 MB after warm-up
constexpr auto kWarmup = 30s;                     // and at least one drop/reconnect cycle
constexpr auto kSteadyAfterReconnect = 3s;        // samples count as "connected" only this long after valid again
constexpr int kWindow = 10;                       // samples in the baseline and the final window
constexpr auto kReconnectBound = 20s;             // camera back -> valid again within this, or the soak fails
constexpr auto kFinalSteady = 13s;                // the run ends with the camera connected this long
constexpr auto kOverrun = 60s;                    // hard limit beyond the soak duration

std::int64_t ns(Clock::time_point t) {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(t.time_since_epoch()).count();
}
double ms(std::int64_t dns) { return static_cast<double>(dns) / 1e6; }

int soak_seconds() {
    const char* e = std::getenv("SEAMTRACK_SOAK_SECONDS");
    if (e == nullptr || *e == '\0') return SEAMTRACK_SOAK_DEFAULT_SECONDS;
    const int s = std::atoi(e);
    return s > 0 ? s : SEAMTRACK_SOAK_DEFAULT_SECONDS;
}

// The pre-trigger ring's bound in the soak (recording.pretrigger_mb): 2 s at 100 frames/s
// would be ~90 MB of 768x576 frames, so the MB bound is what holds it.
constexpr double kPretriggerMb = 8;

// One file for both processes: the camera takes simulation + geometry, the service camera +
// geometry + recording (recordings enabled, so the pre-trigger ring runs all along; nothing
// triggers one, so nothing is written).
std::string config_yaml(const std::string& recordings_dir) {
    return R"(
camera: { source: 127.0.0.1 }
simulation: { frame_rate_hz: 100, ring_frames: 16, seed: 5 }
geometry: { focal_px: 1700, cx: 383.5, cy: 287.5, height_mm: 260, pitch_deg: 0, width: 768, height: 576 }
recording: { sequences_dir: ")" + recordings_dir + R"(", pretrigger_s: 2, pretrigger_mb: )" +
           std::to_string(static_cast<int>(kPretriggerMb)) + R"( }
log_level: info
)";
}

float f32(const std::vector<std::uint16_t>& r, int addr) {
    return protocol::get_f32(r.data() + addr, protocol::WordOrder::kAbcd);
}

// ------------------------------------------------------------------ /proc
// A field of /proc/PID/status in kB ("VmRSS", "RssAnon"), -1 when absent.
long status_kb(pid_t pid, const std::string& field) {
    std::ifstream in("/proc/" + std::to_string(pid) + "/status");
    std::string line;
    const std::string key = field + ":";
    while (std::getline(in, line))
        if (line.rfind(key, 0) == 0) return std::atol(line.c_str() + key.size());
    return -1;
}
// The memory a leak grows: resident anonymous (heap, thread arenas, mmaps). VmRSS
// also counts pages of the shared libraries (OpenCV alone is ~100 MB mapped),
// which the kernel drops and faults in again as it pleases (seen here: VmRSS
// 122 MB -> 90 MB -> 123 MB within a minute, no swap, nothing freed) -- noise of
// tens of MB against a 1 MB bound. Anonymous memory cannot be paged out without
// swap, so RssAnon moves only when the process allocates or frees.
long anon_rss_kb(pid_t pid) { return status_kb(pid, "RssAnon"); }
long total_rss_kb(pid_t pid) { return status_kb(pid, "VmRSS"); }
int fd_count(pid_t pid) {
    std::error_code ec;
    int n = 0;
    for (fs::directory_iterator it("/proc/" + std::to_string(pid) + "/fd", ec), end; !ec && it != end;
         it.increment(ec))
        ++n;
    return ec ? -1 : n;
}

// Scheduler statistics of every thread of a process: tid -> nanoseconds spent waiting on a
// run queue (runnable but not running), from /proc/PID/task/TID/schedstat. Rebuilt at each
// call from the threads alive now (bounded).
std::vector<std::pair<int, std::uint64_t>> runqueue_wait_ns(pid_t pid) {
    std::vector<std::pair<int, std::uint64_t>> out;
    std::error_code ec;
    for (fs::directory_iterator it("/proc/" + std::to_string(pid) + "/task", ec), end; !ec && it != end;
         it.increment(ec)) {
        std::ifstream in(it->path() / "schedstat");
        std::uint64_t run = 0, wait = 0;
        if (in >> run >> wait) out.emplace_back(std::atoi(it->path().filename().c_str()), wait);
    }
    return out;
}

// UDP sockets on the GVCP port 3956 that do not belong to `own` (0: none is ours): another
// simulated camera (an integration test of another build running at the same time) would
// answer our service's discovery and stream its own scene into the soak.
int foreign_gvcp_sockets(pid_t own) {
    std::vector<std::string> ours;
    if (own > 0) {
        std::error_code ec;
        for (fs::directory_iterator it("/proc/" + std::to_string(own) + "/fd", ec), end; !ec && it != end;
             it.increment(ec)) {
            std::error_code e2;
            const std::string target = fs::read_symlink(it->path(), e2).string();
            if (!e2 && target.rfind("socket:[", 0) == 0) ours.push_back(target.substr(8, target.size() - 9));
        }
    }
    int n = 0;
    for (const char* table : {"/proc/net/udp", "/proc/net/udp6"}) {
        std::ifstream in(table);
        std::string line;
        std::getline(in, line);  // header
        while (std::getline(in, line)) {
            std::istringstream f(line);
            std::string sl, local, remote, st, queues, timer, retr, uid, timeout, inode;
            f >> sl >> local >> remote >> st >> queues >> timer >> retr >> uid >> timeout >> inode;
            const auto colon = local.rfind(':');
            if (colon == std::string::npos || local.substr(colon + 1) != "0F74") continue;
            if (std::find(ours.begin(), ours.end(), inode) == ours.end()) ++n;
        }
    }
    return n;
}

long median(std::vector<long> v) {
    if (v.empty()) return -1;
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}

// ------------------------------------------------------------------ findings
// Counts by kind and the first few messages (bounded, for the failure output).
struct Findings {
    std::mutex mu;
    std::vector<std::string> first;
    std::atomic<std::uint64_t> total{0};
    void note(const std::string& what) {
        ++total;
        std::lock_guard lk(mu);
        if (first.size() < 25) first.push_back(what);
    }
    std::string text() {
        std::lock_guard lk(mu);
        std::string s;
        for (const auto& x : first) s += "  " + x + "\n";
        return s;
    }
};

// What the camera controller (main thread) tells the clients, and what the clients tell it back.
struct Shared {
    std::atomic<bool> stop{false};
    std::int64_t t0_ns = 0;                            // soak start (set before the clients start)
    std::atomic<std::int64_t> last_kill_ns{0};         // the latest camera kill (kept after the restart)
    std::atomic<std::int64_t> dead_since_ns{0};        // camera process killed (and reaped) at; 0 = not dead
    std::atomic<std::uint32_t> epoch{0};               // +1 at each camera restart
    std::atomic<std::uint32_t> restart_seq_floor{0};   // highest sequence seen before that restart
    std::atomic<std::uint32_t> max_seq_seen{0};
    std::atomic<std::int64_t> first_disconnected_ns{0};  // first reply with camera_connected 0 after the kill
    std::atomic<std::int64_t> first_invalid_ns{0};       // first reply with valid 0 after the kill
    std::atomic<std::int64_t> last_valid_after_kill_ns{0};  // send time of the latest valid reply after the kill
    std::atomic<std::int64_t> valid_again_ns{0};       // first valid reply of the current epoch
    std::atomic<std::uint64_t> reads{0};
    Findings torn, status_bad, stale_as_fresh, seq_back, old_after_restart, hb_stall, hb_clock, read_errors;
};

void atomic_max(std::atomic<std::uint32_t>& a, std::uint32_t v) {
    std::uint32_t cur = a.load();
    while (v > cur && !a.compare_exchange_weak(cur, v)) {
    }
}
void set_once(std::atomic<std::int64_t>& a, std::int64_t v) {
    std::int64_t zero = 0;
    a.compare_exchange_strong(zero, v);
}

// ------------------------------------------------------------------ mock PLC
// The mock PLC (tests/support/modbus_client.hpp) with a 0.5 s response timeout.
class Plc : public seamtrack::test::ModbusClient {
public:
    explicit Plc(std::uint16_t port) : ModbusClient(port, 500ms) {}
    bool read_all(std::vector<std::uint16_t>& r) {
        auto all = ModbusClient::read_all();
        r = all ? std::move(*all) : std::vector<std::uint16_t>(reg::count, 0);
        return all.has_value();
    }
};

// Per client, written by its thread only; read by the main thread after the join.
struct ClientStats {
    std::uint64_t reads = 0, valid_reads = 0, errors = 0;
    double max_rtt_ms = 0, sum_rtt_ms = 0;
    double max_hb_gap_ms = 0;
    std::int64_t max_hb_gap_at_ns = 0;
    double max_hb_gap_raw_ms = 0;         // the same, this client's own lateness included
    double max_sched_lag_ms = 0;          // this thread woke up this much later than asked (machine load)
    std::uint64_t slow_replies = 0;       // round trip > 50 ms
    std::uint32_t first_seq = 0, last_seq = 0;
    bool have_seq = false;
};

std::string hex_status(std::uint16_t st) {
    char b[16];
    std::snprintf(b, sizeof b, "0x%04x", st);
    return b;
}

// All checks of one reply. t_send/t_recv: steady ns around the request.
class ReplyChecker {
public:
    ReplyChecker(int id, Shared& sh, ClientStats& st) : id_(id), sh_(sh), st_(st) {}

    // t_sched: when the client meant to send (its 100 Hz tick); t_send/t_recv around the request.
    void check(const std::vector<std::uint16_t>& r, std::int64_t t_sched, std::int64_t t_send, std::int64_t t_recv) {
        const std::uint16_t st = r[reg::status];
        const bool valid = st & sb::valid;
        const std::uint32_t seq = u32(r, reg::sequence);
        char tbuf[32];
        std::snprintf(tbuf, sizeof tbuf, "t=%.3fs ", ms(t_recv - sh_.t0_ns) / 1000);
        const std::string who = tbuf + std::string("client ") + std::to_string(id_) + " seq " + std::to_string(seq) + " status " +
                                hex_status(st) + " age " + std::to_string(r[reg::age_ms]) + ": ";
        const int limit = r[reg::stale_limit_ms];
        const Reply x{r, st, valid, seq, who, limit};
        check_torn(x);
        check_status_bits(x);
        check_freshness(x, t_send, t_recv);
        check_sequence(x);
        check_heartbeat(x, t_sched, t_send, t_recv);
    }

    // A failed read: the heartbeat gap runs on (measured at the next good reply).
    void failed() {}

private:
    // One reply and what check() read from it first.
    struct Reply {
        const std::vector<std::uint16_t>& r;
        std::uint16_t st;
        bool valid;
        std::uint32_t seq;
        const std::string& who;  // "t=... client N seq S status 0x... age A: "
        int limit;               // the stale limit register (ms)
    };

    // Torn: the integer block and the float mirror describe one measurement.
    void check_torn(const Reply& x) {
        const auto& [r, st, valid, seq, who, limit] = x;
        if (u32(r, reg::f_sequence) != seq)
            sh_.torn.note(who + "sequence copy at 32..33 is " + std::to_string(u32(r, reg::f_sequence)));
        auto close_to = [](double i, double f, double scale) {
            return std::isfinite(f) && std::abs(i - f * scale) <= 1.0 + std::abs(f * scale) * 1e-6;
        };
        struct Pair { int i, f; double scale; const char* name; };
        const Pair offsets[] = {{reg::groove_offset_um, reg::f_groove_offset_mm, 1000, "groove"},
                                {reg::calibration_offset_um, reg::f_calibration_offset_mm, 1000, "calibration"},
                                {reg::spacing_um, reg::f_spacing_mm, 1000, "spacing"},
                                {reg::heading_cdeg, reg::f_heading_deg, 100, "heading"},
                                {reg::curvature_upm, reg::f_curvature_per_m, 1e6, "curvature"}};
        for (const Pair& p : offsets) {
            const std::int32_t iv = i32(r, p.i);
            const float fv = f32(r, p.f);
            if (valid) {
                // Valid needs finite offsets (groove, calibration); the other quantities may still be
                // out of range, and then both blocks must say so (INT32_MIN; NaN or beyond the i32 range).
                const bool offset = p.i == reg::groove_offset_um || p.i == reg::calibration_offset_um;
                if (iv == protocol::kInvalidI32 && (offset || !std::isfinite(fv) || std::abs(fv * p.scale) < 2.1e9)) {
                    if (offset) sh_.status_bad.note(who + "valid with " + p.name + " = INT32_MIN");
                    else if (std::isfinite(fv)) sh_.torn.note(who + p.name + " INT32_MIN vs float " + std::to_string(fv));
                } else if (iv != protocol::kInvalidI32 && !close_to(iv, fv, p.scale)) {
                    sh_.torn.note(who + p.name + " int " + std::to_string(iv) + " vs float " + std::to_string(fv));
                }
            } else if (iv != protocol::kInvalidI32 || !std::isnan(fv)) {
                sh_.status_bad.note(who + "not valid but " + p.name + " shows a number (" + std::to_string(iv) +
                                    ", " + std::to_string(fv) + ")");
            }
        }
        const Pair reported[] = {{reg::confidence_groove, reg::f_confidence_groove, 10000, "confidence_groove"},
                                 {reg::confidence_calibration, reg::f_confidence_calibration, 10000,
                                  "confidence_calibration"},
                                 {reg::fps_x100, reg::f_fps, 100, "fps"},
                                 {reg::latency_x10, reg::f_latency_ms, 10, "latency"}};
        for (const Pair& p : reported) {
            const double iv = r[p.i];
            const float fv = f32(r, p.f);
            if (iv == 65535 && fv * p.scale >= 65535) continue;  // saturated
            if (!close_to(iv, fv, p.scale))
                sh_.torn.note(who + p.name + " int " + std::to_string(iv) + " vs float " + std::to_string(fv));
        }
        if (std::abs(r[reg::age_ms] - f32(r, reg::f_age_ms)) > 1.0f)
            sh_.torn.note(who + "age " + std::to_string(r[reg::age_ms]) + " vs float " +
                          std::to_string(f32(r, reg::f_age_ms)));
    }

    // The status bits self-consistent; the constant and reserved registers as they must be.
    void check_status_bits(const Reply& x) {
        const auto& [r, st, valid, seq, who, limit] = x;
        const int mode_bits = ((st & sb::tracking) ? 1 : 0) + ((st & sb::detecting) ? 1 : 0) + ((st & sb::lost) ? 1 : 0);
        const std::uint16_t mode = r[reg::mode];
        const std::uint16_t mode_bit = mode == 0 ? sb::detecting : mode == 1 ? sb::tracking : mode == 2 ? sb::lost : 0;
        if (mode_bits != 1 || !(st & mode_bit))
            sh_.status_bad.note(who + "mode " + std::to_string(mode) + " vs mode bits");
        if (valid && (!(st & sb::found) || !(st & sb::camera_connected) || (st & sb::fault) || (st & sb::stale) ||
                      !(st & sb::enabled)))
            sh_.status_bad.note(who + "valid without found/connected/enabled or with fault/stale");
        if (r[reg::age_ms] > limit && !(st & sb::stale)) sh_.status_bad.note(who + "older than the limit, not stale");
        if (r[reg::age_ms] < limit && (st & sb::stale)) sh_.status_bad.note(who + "stale bit on a fresh result");
        if (st & 0xFE00) sh_.status_bad.note(who + "reserved status bits set");
        if (limit != kStaleLimitMs || r[reg::map_version] != protocol::kRegisterMapVersion ||
            r[reg::f_word_order] != 0)
            sh_.status_bad.note(who + "stale_limit/map_version/word order registers changed");
        for (int a = 27; a <= 31; ++a)
            if (r[a] != 0) sh_.status_bad.note(who + "reserved register " + std::to_string(a) + " not 0");
        for (int a = 55; a <= 63; ++a)
            if (r[a] != 0) sh_.status_bad.note(who + "reserved register " + std::to_string(a) + " not 0");
    }

    // Stale as fresh: never valid older than the limit, nor (beyond the in-flight allowance)
    // after the camera was killed, nor an old measurement first after a restart; the
    // times of the first disconnected / invalid / valid-again replies for the cycle figures.
    void check_freshness(const Reply& x, std::int64_t t_send, std::int64_t t_recv) {
        const auto& [r, st, valid, seq, who, limit] = x;
        if (valid && r[reg::age_ms] > limit) sh_.stale_as_fresh.note(who + "valid while older than the limit");
        const std::int64_t dead = sh_.dead_since_ns.load();
        if (dead != 0) {
            if (!(st & sb::camera_connected)) set_once(sh_.first_disconnected_ns, t_recv);
            if (!valid) set_once(sh_.first_invalid_ns, t_recv);
            if (valid) {
                std::int64_t cur = sh_.last_valid_after_kill_ns.load();
                while (t_send > cur && !sh_.last_valid_after_kill_ns.compare_exchange_weak(cur, t_send)) {
                }
                if (t_send - dead > std::int64_t{limit + kInFlightAllowanceMs} * 1'000'000)
                    sh_.stale_as_fresh.note(who + "valid " + std::to_string(ms(t_send - dead)) +
                                            " ms after the camera process was killed");
            }
        }
        const std::uint32_t epoch = sh_.epoch.load();
        if (epoch != epoch_) {
            epoch_ = epoch;
            floor_ = sh_.restart_seq_floor.load();
            need_new_ = true;
        }
        if (valid && need_new_) {
            need_new_ = false;
            if (seq <= floor_)
                sh_.old_after_restart.note(who + "first valid after camera restart " + std::to_string(epoch) +
                                           " is not newer than " + std::to_string(floor_));
            if (dead == 0 && epoch > 0) set_once(sh_.valid_again_ns, t_recv);
        }
    }

    // The sequence never goes backwards on one connection (valid or not, and among the valid).
    void check_sequence(const Reply& x) {
        const auto& [r, st, valid, seq, who, limit] = x;
        if (st_.have_seq && seq < st_.last_seq)
            sh_.seq_back.note(who + "sequence went back from " + std::to_string(st_.last_seq) +
                              (valid ? " (valid)" : ""));
        if (valid) {
            if (have_valid_ && seq < last_valid_seq_)
                sh_.seq_back.note(who + "valid sequence went back from " + std::to_string(last_valid_seq_));
            last_valid_seq_ = seq;
            have_valid_ = true;
            ++st_.valid_reads;
        }
        if (!st_.have_seq) st_.first_seq = seq;
        st_.have_seq = true;
        st_.last_seq = seq;
        atomic_max(sh_.max_seq_seen, seq);
    }

    // The server heartbeat: +1 per 10 ms, never frozen, never behind the clock.
    void check_heartbeat(const Reply& x, std::int64_t t_sched, std::int64_t t_send, std::int64_t t_recv) {
        const auto& [r, st, valid, seq, who, limit] = x;
        const std::uint16_t hb = r[reg::heartbeat];
        if (have_hb_) {
            const int adv = static_cast<std::uint16_t>(hb - prev_hb_);
            const double min_elapsed = ms(t_send - prev_recv_), max_elapsed = ms(t_recv - prev_send_);
            if (adv * 10.0 < min_elapsed - 12.0 || adv * 10.0 > max_elapsed + 12.0)
                sh_.hb_clock.note(who + "heartbeat advanced " + std::to_string(adv) + " ticks in " +
                                  std::to_string(min_elapsed) + ".." + std::to_string(max_elapsed) + " ms");
            // The time the PLC held the same heartbeat, from reply to reply, less the time this
            // client itself sent late (its thread not woken on time: the test machine, not the
            // server). A server that answers late, or answers with a frozen heartbeat, counts in full.
            const std::int64_t lateness = std::max<std::int64_t>(0, t_send - std::max(t_sched, prev_recv_));
            run_ns_ += t_recv - prev_recv_ - lateness;
            if (hb != prev_hb_) {
                const double gap = ms(run_ns_), raw = ms(t_recv - hb_changed_recv_);
                if (gap > st_.max_hb_gap_ms) {
                    st_.max_hb_gap_ms = gap;
                    st_.max_hb_gap_at_ns = t_recv;
                }
                st_.max_hb_gap_raw_ms = std::max(st_.max_hb_gap_raw_ms, raw);
                if (gap > kHeartbeatGapBoundMs) {
                    const std::int64_t k = sh_.last_kill_ns.load();
                    sh_.hb_stall.note(who + "heartbeat did not advance for " + std::to_string(gap) + " ms (" +
                                      std::to_string(raw) + " ms with this client's own lateness), rtt " +
                                      std::to_string(ms(t_recv - t_send)) + " ms" +
                                      (k ? ", " + std::to_string(ms(t_send - k)) + " ms after the last camera kill" : ""));
                }
                hb_changed_recv_ = t_recv;
                run_ns_ = 0;
            }
        } else {
            hb_changed_recv_ = t_recv;
        }
        have_hb_ = true;
        prev_hb_ = hb;
        prev_send_ = t_send;
        prev_recv_ = t_recv;
    }

    int id_;
    Shared& sh_;
    ClientStats& st_;
    std::uint32_t epoch_ = 0, floor_ = 0;
    bool need_new_ = false;
    std::uint32_t last_valid_seq_ = 0;
    bool have_valid_ = false;
    bool have_hb_ = false;
    std::uint16_t prev_hb_ = 0;
    std::int64_t prev_send_ = 0, prev_recv_ = 0, hb_changed_recv_ = 0, run_ns_ = 0;
};

void client_loop(int id, Plc& plc, Shared& sh, ClientStats& st, Clock::time_point hard_deadline) {
    ReplyChecker checker(id, sh, st);
    std::vector<std::uint16_t> r;
    // Spread the 16 clients over the 10 ms period.
    auto next = Clock::now() + std::chrono::microseconds(id * 10000 / kClients);
    while (!sh.stop && Clock::now() < hard_deadline) {
        std::this_thread::sleep_until(next);
        const auto sched = next;
        st.max_sched_lag_ms =
            std::max(st.max_sched_lag_ms, std::chrono::duration<double, std::milli>(Clock::now() - next).count());
        next += kPollPeriod;
        if (const auto now = Clock::now(); now > next + kPollPeriod) next = now;  // never a burst to catch up
        if (!plc.connected() && !plc.connect()) {
            ++st.errors;
            sh.read_errors.note("client " + std::to_string(id) + ": reconnect failed");
            std::this_thread::sleep_for(100ms);
            continue;
        }
        const auto t0 = Clock::now();
        const bool ok = plc.read_all(r);
        const auto t1 = Clock::now();
        if (!ok) {
            ++st.errors;
            sh.read_errors.note("client " + std::to_string(id) + ": read failed: " + modbus_strerror(errno));
            checker.failed();
            plc.close();
            continue;
        }
        const double rtt = std::chrono::duration<double, std::milli>(t1 - t0).count();
        ++st.reads;
        ++sh.reads;
        st.max_rtt_ms = std::max(st.max_rtt_ms, rtt);
        st.sum_rtt_ms += rtt;
        if (rtt > 50) ++st.slow_replies;
        checker.check(r, ns(sched), ns(t0), ns(t1));
    }
}

// Joins the client threads on every way out of the test (set stop first).
struct ThreadGuard {
    Shared& sh;
    std::vector<std::thread> threads;
    ~ThreadGuard() { join(); }
    void join() {
        sh.stop = true;
        for (auto& t : threads)
            if (t.joinable()) t.join();
    }
};

// Running min/max/median windows of the resource samples.
struct ResourceTrack {
    long rss_first = -1, rss_last = -1, rss_max = -1;
    int fd_first = -1, fd_last = -1, fd_max = -1;
    std::vector<long> base_rss;  // the first kWindow connected samples after warm-up
    std::vector<int> base_fd;
    std::array<long, kWindow> end_rss{};  // ring of the last kWindow connected samples
    std::array<int, kWindow> end_fd{};
    std::size_t end_n = 0;
    void sample(long rss, int fd, bool post_warmup_connected) {
        if (rss_first < 0) rss_first = rss;
        if (fd_first < 0) fd_first = fd;
        rss_last = rss;
        fd_last = fd;
        rss_max = std::max(rss_max, rss);
        fd_max = std::max(fd_max, fd);
        if (!post_warmup_connected) return;
        if (base_rss.size() < kWindow) {
            base_rss.push_back(rss);
            base_fd.push_back(fd);
        }
        end_rss[end_n % kWindow] = rss;
        end_fd[end_n % kWindow] = fd;
        ++end_n;
    }
    bool complete() const { return base_rss.size() == kWindow && end_n >= 2 * kWindow; }
    long base_rss_median() const { return median(base_rss); }
    long end_rss_median() const {
        return median(std::vector<long>(end_rss.begin(), end_rss.begin() + std::min<std::size_t>(end_n, kWindow)));
    }
    // Least of a window: a transient descriptor (an HTTP connection being closed) does not count, a leak does.
    int base_fd_min() const { return base_fd.empty() ? -1 : *std::min_element(base_fd.begin(), base_fd.end()); }
    int end_fd_min() const {
        if (end_n == 0) return -1;
        return *std::min_element(end_fd.begin(), end_fd.begin() + std::min<std::size_t>(end_n, kWindow));
    }
};

// ------------------------------------------------------------------ the soak's parts
// The camera process, `seamtrack simcam` at kFps on the soak's configuration,
// started again after each kill (its log file afresh each time).
class SimCam {
public:
    explicit SimCam(const std::string& dir)
        : argv_{bin_dir() + "/seamtrack", "simcam", "--config", dir + "/seamtrack.yaml", "--fps",
                std::to_string(static_cast<int>(kFps))},
          log_(dir + "/camera.log") {}
    // Starts it and waits (20 s) for it to serve: false when it did not come up.
    bool start() {
        fs::remove(log_);
        proc_ = std::make_unique<ChildProcess>(argv_, log_);
        const bool up =
            wait_for([&] { return proc_->log().find("serving") != std::string::npos || !proc_->running(); }, 20s);
        return up && proc_->running();
    }
    ChildProcess& proc() { return *proc_; }

private:
    std::vector<std::string> argv_;
    std::string log_;
    std::unique_ptr<ChildProcess> proc_;
};

// The camera schedule: SIGKILL every 20..30 s, restart 1.5..3 s later, then wait
// for a valid result; what each cycle showed the PLCs (from Shared) is noted here.
class CameraCycles {
public:
    CameraCycles(SimCam& cam, Shared& sh, Clock::time_point t_start)
        : cam_(cam), sh_(sh), next_kill_(t_start + uniform_ms(20000, 30000)), steady_since_(t_start) {}

    // One step of the schedule at `now`: false when the soak cannot go on (a
    // restart failed, or no valid result within kReconnectBound of one).
    bool step(Clock::time_point now, Clock::time_point soak_end) {
        if (cam_state_ == Cam::kAlive && now >= next_kill_ &&
            now + 3s + 10s + kFinalSteady <= soak_end) {  // dead + typical reconnect + final window must fit
            kill();
        } else if (cam_state_ == Cam::kDead && now >= restart_at_) {
            note_cycle();
            return restart();
        } else if (cam_state_ == Cam::kBack) {
            if (const std::int64_t v = sh_.valid_again_ns; v != 0) {
                max_reconnect_s = std::max(max_reconnect_s, ms(v - ns(restarted_at_)) / 1000);
                ++cycles;
                cam_state_ = Cam::kAlive;
                steady_since_ = Clock::now();
            } else if (now - restarted_at_ > kReconnectBound) {
                problems.note("not valid again within " + std::to_string(kReconnectBound.count()) +
                              " s of the camera restart");
                return false;
            }
        }
        return true;
    }
    bool dead() const { return cam_state_ == Cam::kDead; }
    // Connected and valid for `d` at `at`.
    bool steady_for(Clock::duration d, Clock::time_point at) const {
        return cam_state_ == Cam::kAlive && at - steady_since_ >= d;
    }

    int cycles = 0;
    double max_disc_ms = 0, max_invalid_ms = 0, max_valid_after_kill_ms = 0, max_reconnect_s = 0;
    Findings problems;

private:
    enum class Cam { kAlive, kDead, kBack };  // kBack: restarted, waiting for a valid result

    std::chrono::milliseconds uniform_ms(int lo, int hi) {
        return std::chrono::milliseconds(std::uniform_int_distribution<int>(lo, hi)(rng_));
    }
    void kill() {
        sh_.first_disconnected_ns = 0;
        sh_.first_invalid_ns = 0;
        sh_.last_valid_after_kill_ns = 0;
        cam_.proc().kill_now();  // SIGKILL + reap
        killed_at_ = Clock::now();
        sh_.dead_since_ns = ns(killed_at_);
        sh_.last_kill_ns = ns(killed_at_);
        restart_at_ = killed_at_ + uniform_ms(1500, 3000);
        next_kill_ = killed_at_ + uniform_ms(20000, 30000);
        cam_state_ = Cam::kDead;
    }
    // What the PLCs saw between the kill and now.
    void note_cycle() {
        const std::int64_t disc = sh_.first_disconnected_ns, inval = sh_.first_invalid_ns,
                           last_valid = sh_.last_valid_after_kill_ns;
        const std::int64_t k = ns(killed_at_);
        if (disc == 0)
            problems.note("cycle " + std::to_string(cycles + 1) + ": camera_connected never 0");
        else
            max_disc_ms = std::max(max_disc_ms, ms(disc - k));
        if (inval == 0)
            problems.note("cycle " + std::to_string(cycles + 1) + ": valid never 0");
        else
            max_invalid_ms = std::max(max_invalid_ms, ms(inval - k));
        if (last_valid != 0) max_valid_after_kill_ms = std::max(max_valid_after_kill_ms, ms(last_valid - k));
        if (disc != 0 && ms(disc - k) > kDisconnectDetectBoundMs)
            problems.note("cycle " + std::to_string(cycles + 1) + ": camera_connected 0 only after " +
                          std::to_string(ms(disc - k)) + " ms");
    }
    // The restart: everything seen so far is "old".
    bool restart() {
        sh_.valid_again_ns = 0;
        sh_.restart_seq_floor = sh_.max_seq_seen.load();
        sh_.dead_since_ns = 0;
        ++sh_.epoch;
        if (!cam_.start()) {
            problems.note("camera restart failed: " + cam_.proc().log());
            return false;
        }
        restarted_at_ = Clock::now();
        cam_state_ = Cam::kBack;
        return true;
    }

    SimCam& cam_;
    Shared& sh_;
    std::mt19937 rng_{20240607};
    Cam cam_state_ = Cam::kAlive;
    Clock::time_point next_kill_, restart_at_{}, restarted_at_{}, killed_at_{};
    Clock::time_point steady_since_;  // connected and valid since
};

// /metrics and /snapshot.jpg, fetched once a second.
struct HttpScrapes {
    std::uint64_t ok = 0, failed = 0, snapshot_stale_as_fresh = 0;
    double max_ms = 0;
    // seamtrack_sequence_pretrigger_bytes: the largest value seen, and in how many scrapes.
    double ring_max_bytes = 0;
    std::uint64_t ring_samples = 0;

    void scrape(Daemon& d) {
        for (const char* target : {"/metrics", "/snapshot.jpg"}) {
            const auto h0 = Clock::now();
            auto resp = d.get(target);
            max_ms = std::max(max_ms, std::chrono::duration<double, std::milli>(Clock::now() - h0).count());
            const bool snap = std::string(target) == "/snapshot.jpg";
            if (!resp || resp->status != 200 ||
                (snap ? resp->body.size() < 1000 || static_cast<unsigned char>(resp->body[0]) != 0xFF ||
                            static_cast<unsigned char>(resp->body[1]) != 0xD8
                      : resp->body.find("seamtrack_frames_processed_total") == std::string::npos)) {
                ++failed;
                continue;
            }
            ++ok;
            if (!snap) {
                const double ring = metric(resp->body, "seamtrack_sequence_pretrigger_bytes");
                if (std::isfinite(ring)) {
                    ring_max_bytes = std::max(ring_max_bytes, ring);
                    ++ring_samples;
                }
            }
            if (snap && resp->header("x-seamtrack-valid") == "1" &&
                std::atol(resp->header("x-seamtrack-frame-age-ms").c_str()) > kStaleLimitMs + 5)
                ++snapshot_stale_as_fresh;
        }
    }
};

// How long the service's most-waiting thread stood in a run queue during one
// second: tells a loaded machine (the service not given a CPU) from a service
// that blocks itself.
struct RunqueueWatch {
    std::vector<std::pair<int, std::uint64_t>> prev;
    double max_ms = 0;
    Clock::time_point max_at;

    void sample(pid_t pid) {
        auto waits = runqueue_wait_ns(pid);
        for (const auto& [tid, w] : waits)
            for (const auto& [ptid, pw] : prev)
                if (tid == ptid && w >= pw && ms(static_cast<std::int64_t>(w - pw)) > max_ms) {
                    max_ms = ms(static_cast<std::int64_t>(w - pw));
                    max_at = Clock::now();
                }
        prev = std::move(waits);
    }
};

// The clients' figures together: sums, and the worst of the maxima.
ClientStats combined(const std::vector<ClientStats>& stats) {
    ClientStats all;
    for (const ClientStats& s : stats) {
        all.reads += s.reads;
        all.valid_reads += s.valid_reads;
        all.errors += s.errors;
        all.max_rtt_ms = std::max(all.max_rtt_ms, s.max_rtt_ms);
        all.sum_rtt_ms += s.sum_rtt_ms;
        if (s.max_hb_gap_ms > all.max_hb_gap_ms) {
            all.max_hb_gap_ms = s.max_hb_gap_ms;
            all.max_hb_gap_at_ns = s.max_hb_gap_at_ns;
        }
        all.max_sched_lag_ms = std::max(all.max_sched_lag_ms, s.max_sched_lag_ms);
        all.max_hb_gap_raw_ms = std::max(all.max_hb_gap_raw_ms, s.max_hb_gap_raw_ms);
        all.slow_replies += s.slow_replies;
    }
    return all;
}

std::uint64_t total_findings(const Shared& sh) {
    return sh.torn.total + sh.status_bad.total + sh.stale_as_fresh.total + sh.seq_back.total +
           sh.old_after_restart.total + sh.hb_stall.total + sh.hb_clock.total + sh.read_errors.total;
}

// The frame counters at the end, with the flow stopped.
struct FrameAccounts {
    std::string metrics;  // the /metrics text they were read from
    double processed = 0, superseded = 0, dropped_camera = 0, missing = 0, reconnects = 0, delivered = 0;
    bool have_rejected = false;  // /status reports engine.rejected
    double rejected = 0;
    std::uint32_t seq_final = 0;
    double seq_expected = 0, unaccounted = 0;
};

// The whole soak: the processes and clients it starts, each phase one method,
// the figures they leave for the next.
class Soak {
public:
    explicit Soak(int seconds) : seconds_(seconds), dir_(temp_dir("soak")), cam_(dir_) {}

    // The camera process (once GVCP is free), seamtrackd, the connected clients and a first valid result.
    void start() {
        write_file(dir_ + "/seamtrack.yaml", config_yaml(dir_ + "/recordings"));
        // Nobody else may serve a GigE camera on loopback meanwhile (RESOURCE_LOCK loopback_gige covers
        // one ctest run only): wait for the port to be free.
        if (foreign_gvcp_sockets(0) > 0) {
            std::printf("[ soak     ] GVCP port 3956 is in use by another process: waiting (at most 120 s)\n");
            std::fflush(stdout);
            ASSERT_TRUE(wait_for([] { return foreign_gvcp_sockets(0) == 0; }, 120s, 500ms))
                << "GVCP port 3956 stayed in use by another process (a concurrent integration test?)";
        }
        ASSERT_TRUE(cam_.start()) << "seamtrack simcam did not start (port 3956 in use?)\n" << cam_.proc().log();

        d_ = std::make_unique<Daemon>("soak-daemon", config_yaml(dir_ + "/recordings"));
        ASSERT_TRUE(d_->wait_http(20s)) << d_->proc.log();
        pid_ = d_->proc.pid();

        // The clients: connected before the soak clock starts; constant for the whole run.
        for (int i = 0; i < kClients; ++i) {
            plcs_.push_back(std::make_unique<Plc>(d_->modbus_port));
            ASSERT_TRUE(wait_for([&] { return plcs_.back()->connect(); }, 5s)) << "client " << i << "\n"
                                                                               << d_->proc.log();
        }
        std::vector<std::uint16_t> r;
        ASSERT_TRUE(wait_for([&] { return plcs_[0]->read_all(r) && bit(r, sb::valid); }, 30s, 50ms))
            << "never valid on the camera process\n"
            << d_->proc.log();
    }

    // The clients polling on their threads; on this one the camera schedule, the
    // scrapes and the samples until the soak is over (or cannot go on).
    void run() {
        t_start_ = Clock::now();
        const auto soak_end = t_start_ + std::chrono::seconds(seconds_);
        const auto hard_deadline = soak_end + kOverrun;
        sh_.t0_ns = ns(t_start_);
        for (int i = 0; i < kClients; ++i)
            guard_.threads.emplace_back(client_loop, i, std::ref(*plcs_[i]), std::ref(sh_), std::ref(stats_[i]),
                                        hard_deadline);
        cycles_ = std::make_unique<CameraCycles>(cam_, sh_, t_start_);
        runqueue_.max_at = t_start_;
        bool warm = false;
        Clock::time_point next_scrape = t_start_, next_progress = t_start_ + 30s;
        while (Clock::now() < hard_deadline) {
            const auto now = Clock::now();
            if (cycles_->steady_for(kFinalSteady, now) && now >= soak_end) break;
            if (!d_->proc.running()) break;
            if (!cycles_->step(now, soak_end)) break;
            if (!warm && now - t_start_ >= kWarmup && cycles_->cycles >= 1) warm = true;
            if (now >= next_scrape) {  // scrapes and samples, once a second
                next_scrape += 1s;
                if (foreign_gvcp_sockets(cycles_->dead() ? 0 : cam_.proc().pid()) > 0) {
                    port_clash_ = "another process opened GVCP port 3956 " +
                                  std::to_string(std::chrono::duration<double>(now - t_start_).count()) +
                                  " s into the soak (a concurrent integration test?): the service may have talked "
                                  "to its camera; the soak's results are void";
                    break;
                }
                scrapes_.scrape(*d_);
                // After the fetches: no connection of ours is open to the HTTP server now.
                std::this_thread::sleep_for(20ms);
                const bool connected_steady = cycles_->steady_for(kSteadyAfterReconnect, Clock::now());
                res_.sample(anon_rss_kb(pid_), fd_count(pid_), warm && connected_steady);
                runqueue_.sample(pid_);
            }
            if (now >= next_progress) {
                next_progress += 30s;
                std::printf("[ soak     ] t=%.0f s reads=%llu cycles=%d rss_kb=%ld fds=%d findings=%llu\n",
                            std::chrono::duration<double>(now - t_start_).count(),
                            static_cast<unsigned long long>(sh_.reads.load()), cycles_->cycles, res_.rss_last,
                            res_.fd_last, static_cast<unsigned long long>(total_findings(sh_)));
                std::fflush(stdout);
            }
            std::this_thread::sleep_for(10ms);
        }
        soak_s_ = std::chrono::duration<double>(Clock::now() - t_start_).count();
        guard_.join();
        all_ = combined(stats_);
    }

    // The run counts: no other camera on the port, seamtrackd alive throughout.
    void expect_run_undisturbed() {
        ASSERT_TRUE(port_clash_.empty()) << port_clash_;
        ASSERT_TRUE(d_->proc.running()) << "seamtrackd died during the soak\n" << d_->proc.log();
    }

    // Frame accounting, with the flow stopped so nothing is in flight: the camera is
    // stopped, the engine drains the hand-off (<= 2 frames), the supervisor refreshes the
    // metrics (every 100 ms).
    void read_frame_accounts() {
        ASSERT_TRUE(cam_.proc().stop(SIGTERM, 10s)) << "seamtrack simcam did not stop on SIGTERM";
        const auto cam_stopped = Clock::now();
        nlohmann::json status;
        ASSERT_TRUE(wait_for(
            [&] {
                auto s = d_->get("/status");
                if (!s || s->status != 200) return false;
                status = nlohmann::json::parse(s->body, nullptr, false);
                return !status.is_discarded() && !status["camera"]["connected"].get<bool>();
            },
            5s, 50ms))
            << "camera still connected after its process stopped";
        std::this_thread::sleep_for(std::max(Clock::duration(0), cam_stopped + 1500ms - Clock::now()));
        auto m = d_->get("/metrics");
        auto s = d_->get("/status");
        std::vector<std::uint16_t> regs;
        ASSERT_TRUE(m && s && (plcs_[0]->read_all(regs) || (plcs_[0]->connect() && plcs_[0]->read_all(regs))))
            << "final reads failed";
        status = nlohmann::json::parse(s->body);
        FrameAccounts& a = accounts_;
        a.metrics = m->body;
        a.processed = metric(m->body, "seamtrack_frames_processed_total");
        a.superseded = metric(m->body, "seamtrack_frames_dropped_total{reason=\"superseded\"}");
        a.dropped_camera = metric(m->body, "seamtrack_frames_dropped_total{reason=\"camera\"}");
        a.missing = metric(m->body, "seamtrack_camera_errors_total{kind=\"missing\"}");
        a.reconnects = metric(m->body, "seamtrack_camera_reconnects_total");
        a.delivered = status["camera"]["frames"].get<double>();  // /metrics has no delivered counter
        // Frames the engine refused (wrong size): /status engine.rejected when the service reports it.
        a.have_rejected = status["engine"].contains("rejected");
        a.rejected = a.have_rejected ? status["engine"]["rejected"].get<double>() : 0.0;
        a.seq_final = u32(regs, reg::sequence);
        // pipeline.cpp: the sequence is +1 for every processed frame and every rejected one
        // (re-publishing on a camera loss or stall keeps it), from 0 at start.
        a.seq_expected = std::fmod(a.processed + a.rejected, 4294967296.0);
        a.unaccounted = a.delivered - (a.processed + a.superseded + a.rejected);
    }

    // The figures, one per line.
    void print_figures() const {
        const CameraCycles& c = *cycles_;
        const FrameAccounts& a = accounts_;
        const ClientStats& all = all_;
        std::printf("soak: duration_s=%.0f clients=%d reads=%llu valid_reads=%llu read_errors=%llu\n", soak_s_,
                    kClients, static_cast<unsigned long long>(all.reads),
                    static_cast<unsigned long long>(all.valid_reads), static_cast<unsigned long long>(all.errors));
        std::printf("soak: torn=%llu status_inconsistent=%llu\n", static_cast<unsigned long long>(sh_.torn.total),
                    static_cast<unsigned long long>(sh_.status_bad.total));
        std::printf(
            "soak: stale_as_fresh=%llu (registers %llu, old measurement after restart %llu, snapshot %llu) "
            "seq_backwards=%llu\n",
            static_cast<unsigned long long>(stale_as_fresh()),
            static_cast<unsigned long long>(sh_.stale_as_fresh.total.load()),
            static_cast<unsigned long long>(sh_.old_after_restart.total.load()),
            static_cast<unsigned long long>(scrapes_.snapshot_stale_as_fresh),
            static_cast<unsigned long long>(sh_.seq_back.total.load()));
        std::printf(
            "soak: camera_cycles=%d reconnects_metric=%.0f max_disconnect_detect_ms=%.0f (bound %d) "
            "max_valid_drop_ms=%.0f max_valid_after_kill_ms=%.0f (bound %d) max_reconnect_s=%.1f\n",
            c.cycles, a.reconnects, c.max_disc_ms, kDisconnectDetectBoundMs, c.max_invalid_ms,
            c.max_valid_after_kill_ms, kStaleLimitMs + kInFlightAllowanceMs, c.max_reconnect_s);
        std::printf(
            "soak: max_heartbeat_gap_ms=%.1f (bound %d, at t=%.1f s) heartbeat_clock_errors=%llu "
            "max_rtt_ms=%.1f mean_rtt_ms=%.2f slow_replies_50ms=%llu client_max_wakeup_lag_ms=%.1f "
            "max_heartbeat_gap_raw_ms=%.1f\n",
            all.max_hb_gap_ms, kHeartbeatGapBoundMs, ms(all.max_hb_gap_at_ns - sh_.t0_ns) / 1000,
            static_cast<unsigned long long>(sh_.hb_clock.total.load()), all.max_rtt_ms,
            all.reads ? all.sum_rtt_ms / all.reads : 0.0, static_cast<unsigned long long>(all.slow_replies),
            all.max_sched_lag_ms, all.max_hb_gap_raw_ms);
        std::printf(
            "soak: service_max_runqueue_wait_ms_per_s=%.0f (at t=%.0f s; one thread, runnable but not given "
            "a CPU: machine load)\n",
            runqueue_.max_ms, std::chrono::duration<double>(runqueue_.max_at - t_start_).count());
        std::printf(
            "soak: frames delivered=%.0f processed=%.0f superseded=%.0f rejected=%.0f%s unaccounted=%.0f "
            "camera_dropped=%.0f (missing %.0f)\n",
            a.delivered, a.processed, a.superseded, a.rejected, a.have_rejected ? "" : " (not reported)", a.unaccounted,
            a.dropped_camera, a.missing);
        std::printf("soak: sequence final=%u expected=%.0f (processed+rejected) advance_seen=%u\n", a.seq_final,
                    a.seq_expected, stats_[0].last_seq - stats_[0].first_seq);
        std::printf(
            "soak: rss_anon_kb first=%ld last=%ld max=%ld base_median=%ld end_median=%ld rss_growth_kb=%ld "
            "(bound <%ld) vm_rss_kb_at_end=%ld\n",
            res_.rss_first, res_.rss_last, res_.rss_max, res_.base_rss_median(), res_.end_rss_median(), rss_growth(),
            kRssGrowthBoundKb, total_rss_kb(pid_));
        std::printf("soak: fds first=%d last=%d max=%d base=%d end=%d fd_growth=%d\n", res_.fd_first, res_.fd_last,
                    res_.fd_max, res_.base_fd_min(), res_.end_fd_min(), fd_growth());
        std::printf("soak: pre-trigger ring max %.2f MB (bound %.0f MB) over %llu scrapes\n",
                    scrapes_.ring_max_bytes / (1024.0 * 1024.0), kPretriggerMb,
                    static_cast<unsigned long long>(scrapes_.ring_samples));
        std::printf("soak: http ok=%llu failed=%llu max_ms=%.0f\n", static_cast<unsigned long long>(scrapes_.ok),
                    static_cast<unsigned long long>(scrapes_.failed), scrapes_.max_ms);
        std::printf(
            "soak: reads=%llu torn=%llu stale_as_fresh=%llu max_heartbeat_gap_ms=%.1f max_rtt_ms=%.1f "
            "rss_growth_kb=%ld fd_growth=%d unaccounted_frames=%.0f seq_vs_processed=%.0f\n",
            static_cast<unsigned long long>(all.reads), static_cast<unsigned long long>(sh_.torn.total),
            static_cast<unsigned long long>(stale_as_fresh()), all.max_hb_gap_ms, all.max_rtt_ms, rss_growth(),
            fd_growth(), a.unaccounted, static_cast<double>(a.seq_final) - a.seq_expected);
        std::fflush(stdout);
    }

    // What the PLCs saw, the camera cycles, the scrapes, the frame accounting and,
    // after warm-up, the resources (fatal when too few samples for them).
    void expect_figures() {
        const CameraCycles& c = *cycles_;
        const FrameAccounts& a = accounts_;
        const ClientStats& all = all_;
        EXPECT_EQ(all.errors, 0u) << sh_.read_errors.text();
        EXPECT_GT(static_cast<double>(all.reads), 0.7 * kClients * 100 * soak_s_)
            << "the clients did not poll at ~100 Hz";
        EXPECT_EQ(sh_.torn.total, 0u) << sh_.torn.text();
        EXPECT_EQ(sh_.status_bad.total, 0u) << sh_.status_bad.text();
        EXPECT_EQ(sh_.stale_as_fresh.total, 0u) << sh_.stale_as_fresh.text();
        EXPECT_EQ(sh_.old_after_restart.total, 0u) << sh_.old_after_restart.text();
        EXPECT_EQ(scrapes_.snapshot_stale_as_fresh, 0u) << "/snapshot.jpg said valid on a frame older than the limit";
        EXPECT_EQ(sh_.seq_back.total, 0u) << sh_.seq_back.text();
        EXPECT_EQ(sh_.hb_stall.total, 0u) << sh_.hb_stall.text();
        EXPECT_LE(all.max_hb_gap_ms, kHeartbeatGapBoundMs);
        EXPECT_EQ(sh_.hb_clock.total, 0u) << sh_.hb_clock.text();
        EXPECT_EQ(c.problems.total, 0u) << cycles_->problems.text() << d_->proc.log();
        EXPECT_GE(c.cycles, seconds_ >= 60 ? std::max(1, (seconds_ - 25) / 30) : 0) << "too few camera drop cycles";
        EXPECT_EQ(a.reconnects, static_cast<double>(c.cycles))
            << "seamtrack_camera_reconnects_total vs the camera restarts";
        EXPECT_EQ(scrapes_.failed, 0u);
        EXPECT_GT(scrapes_.ring_max_bytes, 0) << "the pre-trigger ring never held a frame";
        EXPECT_LE(scrapes_.ring_max_bytes, kPretriggerMb * 1024 * 1024) << "the pre-trigger ring exceeded its bound";
        EXPECT_GE(all.valid_reads, all.reads / 2) << "mostly not valid: the soak did not exercise the valid path";
        // Accounting: every delivered frame is processed, superseded or rejected (nothing in flight now).
        EXPECT_TRUE(std::isfinite(a.processed) && std::isfinite(a.superseded)) << a.metrics;
        EXPECT_GE(a.unaccounted, 0) << "more frames processed/dropped than delivered";
        EXPECT_LE(a.unaccounted, 2) << "frames delivered but neither processed nor counted as dropped";
        EXPECT_EQ(static_cast<double>(a.seq_final), a.seq_expected)
            << "the sequence register does not count processed + rejected frames";
        EXPECT_GE(a.processed, 0.9 * a.delivered - 100) << "the engine processed too few of the frames";
        // Resources, after warm-up.
        ASSERT_TRUE(res_.complete()) << "too few connected samples after warm-up for the resource checks";
        EXPECT_LT(rss_growth(), kRssGrowthBoundKb) << "resident memory grew";
        EXPECT_EQ(fd_growth(), 0) << "file descriptors grew";
    }

    // SIGTERM: exit 0 (and the log's end when anything failed).
    void expect_clean_exit(Clock::time_point wall_start) {
        for (auto& p : plcs_) p->close();
        const auto st = d_->proc.stop(SIGTERM, 10s);
        ASSERT_TRUE(st) << "seamtrackd did not exit within 10 s of SIGTERM";
        EXPECT_TRUE(WIFEXITED(*st) && WEXITSTATUS(*st) == 0) << d_->proc.log();
        std::printf("soak: exit=%d wall_s=%.0f\n", WIFEXITED(*st) ? WEXITSTATUS(*st) : -1,
                    std::chrono::duration<double>(Clock::now() - wall_start).count());
        if (::testing::Test::HasFailure()) {
            const std::string log = d_->proc.log();
            std::printf("seamtrackd log (last 4000 bytes):\n%s\n",
                        log.substr(log.size() > 4000 ? log.size() - 4000 : 0).c_str());
        }
    }

private:
    long rss_growth() const { return res_.end_rss_median() - res_.base_rss_median(); }
    int fd_growth() const { return res_.end_fd_min() - res_.base_fd_min(); }
    std::uint64_t stale_as_fresh() const {
        return sh_.stale_as_fresh.total + sh_.old_after_restart.total + scrapes_.snapshot_stale_as_fresh;
    }

    const int seconds_;
    const std::string dir_;
    SimCam cam_;
    std::unique_ptr<Daemon> d_;
    pid_t pid_ = 0;
    Shared sh_;
    std::vector<std::unique_ptr<Plc>> plcs_;
    std::vector<ClientStats> stats_ = std::vector<ClientStats>(kClients);
    ThreadGuard guard_{sh_, {}};  // after what the client threads use: joined first
    Clock::time_point t_start_{};
    std::unique_ptr<CameraCycles> cycles_;
    HttpScrapes scrapes_;
    ResourceTrack res_;
    RunqueueWatch runqueue_;
    std::string port_clash_;
    double soak_s_ = 0;
    ClientStats all_;
    FrameAccounts accounts_;
};

}  // namespace

TEST(SeamtrackdSoak, FullRateWithPlcsScrapesAndCameraDrops) {
    const int seconds = soak_seconds();
    std::printf("[ soak     ] %d s (SEAMTRACK_SOAK_SECONDS), %d PLC clients at %.0f Hz, camera %.0f fps 768x576\n",
                seconds, kClients, 1000.0 / kPollPeriod.count(), kFps);
    std::fflush(stdout);
    const auto wall_start = Clock::now();

    Soak soak(seconds);
    ASSERT_NO_FATAL_FAILURE(soak.start());
    soak.run();
    ASSERT_NO_FATAL_FAILURE(soak.expect_run_undisturbed());
    ASSERT_NO_FATAL_FAILURE(soak.read_frame_accounts());
    soak.print_figures();
    ASSERT_NO_FATAL_FAILURE(soak.expect_figures());
    soak.expect_clean_exit(wall_start);
}
