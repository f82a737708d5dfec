#include "service/daemon/http_routes.hpp"

#include <cmath>
#include <cstdlib>
#include <optional>
#include <utility>

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "protocol/server.hpp"
#include "service/daemon/metrics.hpp"
#include "service/daemon/pipeline.hpp"
#include "dataset/dataset.hpp"
#include "service/daemon/sequence_recorder.hpp"
#include "service/daemon/snapshot_recorder.hpp"
#include "service/daemon/tar_archive.hpp"
#include "service/daemon/write_policy.hpp"
#include "service/daemon/snapshot_render.hpp"
#include "service/daemon/status_json.hpp"

namespace seamtrack::service {

HttpRoutes::HttpRoutes(RouteSources sources) : src_(std::move(sources)) {}

double HttpRoutes::uptime_s() const {
    return std::chrono::duration<double>(src_.clock->now() - src_.started).count();
}

namespace {
http::Response text(int status, const std::string& body) {
    return http::Response{status, "text/plain; charset=utf-8", body + "\n", {}};
}
http::Response method_not_allowed(const char* allow) {
    http::Response r = text(405, "method not allowed");
    r.headers.emplace_back("Allow", allow);
    return r;
}
// "seconds=2.5" in a query string; nullopt when absent or not a number.
std::optional<double> query_number(const std::string& query, const std::string& key) {
    std::size_t pos = 0;
    while (pos <= query.size()) {
        const std::size_t amp = query.find('&', pos);
        const std::string part = query.substr(pos, amp == std::string::npos ? std::string::npos : amp - pos);
        if (part.rfind(key + "=", 0) == 0) {
            const std::string v = part.substr(key.size() + 1);
            char* end = nullptr;
            const double d = std::strtod(v.c_str(), &end);
            if (v.empty() || end != v.c_str() + v.size() || !std::isfinite(d)) return std::nullopt;
            return d;
        }
        if (amp == std::string::npos) break;
        pos = amp + 1;
    }
    return std::nullopt;
}
}  // namespace

http::Response HttpRoutes::handle(const http::Request& r) {
    src_.metrics.http_request();
    if (r.path == "/record") return r.method == "POST" ? record(r) : method_not_allowed("POST");
    if (r.method == "POST") return method_not_allowed("GET, HEAD");
    if (r.path == "/recordings") return recordings();
    static const std::string kArchives = "/recordings/";
    if (r.path.rfind(kArchives, 0) == 0 && r.path.size() > kArchives.size() + 4 &&
        r.path.compare(r.path.size() - 4, 4, ".tar") == 0)
        return recording_archive(r.path.substr(kArchives.size(), r.path.size() - kArchives.size() - 4));
    if (r.path == "/metrics") return metrics();
    if (r.path == "/status") return status();
    if (r.path == "/snapshot.jpg") return snapshot();
    if (r.path == "/healthz") return healthz();
    if (r.path == "/" || r.path == "/index.html") return live_page();
    return not_found();
}

http::Response HttpRoutes::metrics() {
    // Counters fed by the supervisor; uptime and recording set now.
    const RecorderStats rs = src_.recorder.stats();
    src_.metrics.update_recording(rs.enabled, rs.ok, rs.written, rs.failed, rs.skipped);
    const SequenceRecorderStats ss = src_.sequences.stats();
    src_.metrics.update_sequences(ss.enabled, ss.ok, ss.active, ss.written, ss.failed, ss.refused, ss.ring_bytes);
    return http::Response{200, "text/plain; version=0.0.4; charset=utf-8", src_.metrics.text(uptime_s()), {}};
}

http::Response HttpRoutes::status() {
    StatusContext ctx{src_.version,          uptime_s(), src_.camera_kind, src_.modbus.counters(),
                      src_.modbus.command_state(), src_.clock->now()};
    nlohmann::json j = status_json(src_.pipeline.status(), ctx);
    const RecorderStats rs = src_.recorder.stats();
    j["recording"] = {{"enabled", rs.enabled},       {"dir", rs.dir},
                      {"ok", rs.ok},                 {"written", rs.written},
                      {"failed", rs.failed},         {"skipped", rs.skipped},
                      {"last_error", rs.last_error}, {"last_file", rs.last_file}};
    const ReloadState rl = src_.reload_state();
    const SequenceRecorderStats ss = src_.sequences.stats();
    j["recordings"] = {{"enabled", ss.enabled},           {"dir", ss.dir},
                       {"active", ss.active},             {"active_name", ss.active_name},
                       {"ok", ss.ok},                     {"written", ss.written},
                       {"failed", ss.failed},             {"refused", ss.refused},
                       {"frames_written", ss.frames_written}, {"last_error", ss.last_error},
                       {"last_recording", ss.last_recording}, {"ring_frames", ss.ring_frames},
                       {"ring_bytes", ss.ring_bytes},     {"ring_seconds", ss.ring_seconds}};
    j["config"] = {{"file", rl.config_file},
                   {"reloads_applied", rl.reloads_applied},
                   {"reloads_refused", rl.reloads_refused},
                   {"last_reload_error", rl.last_reload_error},
                   {"restart_required", rl.restart_required}};
    return http::Response{200, "application/json", j.dump(), {}};
}

http::Response HttpRoutes::snapshot() {
    const std::shared_ptr<const SnapshotData> snap = src_.pipeline.snapshot();
    if (!snap) return http::Response{503, "text/plain; charset=utf-8", "no frame yet\n", {}};
    const PipelineStatus s = src_.pipeline.status();
    SnapshotContext ctx;
    ctx.valid = s.valid;
    ctx.age_ms = std::chrono::duration<double, std::milli>(src_.clock->now() - snap->published.capture_time).count();
    ctx.camera_state = to_string(s.camera.state);
    ctx.stalled = s.stalled;
    ctx.fault = s.fault;
    ctx.quality = src_.reload_state().snapshot_quality;
    std::string body;
    {
        // Encoded on request; a valid frame already encoded is served again as it was.
        std::lock_guard lock(jpeg_mutex_);
        if (ctx.valid && jpeg_sequence_ == snap->published.sequence && !jpeg_.empty()) {
            body = jpeg_;
        } else {
            const std::vector<unsigned char> jpg = render_snapshot_jpeg(*snap, ctx);
            body.assign(jpg.begin(), jpg.end());
            jpeg_sequence_ = ctx.valid ? snap->published.sequence : 0;
            jpeg_ = ctx.valid ? body : std::string();
        }
    }
    return http::Response{200,
                          "image/jpeg",
                          std::move(body),
                          {{"X-Seamtrack-Frame-Id", std::to_string(snap->published.frame_id)},
                           {"X-Seamtrack-Frame-Age-Ms", std::to_string(std::lround(ctx.age_ms))},
                           {"X-Seamtrack-Valid", s.valid ? "1" : "0"}}};
}

http::Response HttpRoutes::healthz() const {
    const PipelineStatus s = src_.pipeline.status();
    const bool ok = src_.pipeline.healthy();
    std::string body = ok ? "ok" : "engine stalled";
    body += std::string("\ncamera ") + to_string(s.camera.state) +
            (s.valid ? "\nresult valid\n" : "\nresult not valid\n");
    return http::Response{ok ? 200 : 503, "text/plain; charset=utf-8", body, {}};
}

http::Response HttpRoutes::record(const http::Request& r) {
    const WriteVerdict v = src_.write_policy.check(r.remote, src_.clock->now());
    if (v != WriteVerdict::kAllowed) {
        spdlog::warn("http: POST /record from {} refused: {}", r.remote.empty() ? "?" : r.remote, to_string(v));
        return text(http_status(v), to_string(v));
    }
    const std::optional<double> seconds = query_number(r.query, "seconds");
    if (!seconds) return text(400, "POST /record?seconds=N (N in seconds)");
    std::string message;
    const int status = src_.sequences.trigger(*seconds, "manual", message);
    if (status != 202) return text(status, message);
    spdlog::info("http: recording {} started by {} ({} s after now)", message, r.remote, *seconds);
    nlohmann::json j = {{"name", message}, {"seconds", *seconds}, {"archive", "/recordings/" + message + ".tar"}};
    return http::Response{202, "application/json", j.dump(), {}};
}

http::Response HttpRoutes::recordings() const {
    const SequenceRecorderStats st = src_.sequences.stats();
    nlohmann::json list = nlohmann::json::array();
    for (const RecordingInfo& i : src_.sequences.list()) {
        list.push_back({{"name", i.name},
                        {"frames", i.frames},
                        {"bytes", i.bytes},
                        {"trigger", i.trigger},
                        {"archive", "/recordings/" + i.name + ".tar"}});
    }
    nlohmann::json j = {{"enabled", st.enabled}, {"dir", st.dir},         {"active", st.active},
                        {"active_name", st.active_name}, {"recordings", list}};
    return http::Response{200, "application/json", j.dump(), {}};
}

http::Response HttpRoutes::recording_archive(const std::string& name) const {
    const auto dir = src_.sequences.find(name);
    if (!dir) return not_found();
    // Built in memory on this thread: a recording too large for that is copied from the folder instead.
    constexpr std::uint64_t kMaxArchiveBytes = std::uint64_t{512} << 20;
    for (const RecordingInfo& i : src_.sequences.list()) {
        if (i.name == name && i.bytes > kMaxArchiveBytes)
            return text(503, name + " is " + std::to_string(i.bytes >> 20) +
                                 " MB, more than the 512 MB served as one archive: copy the folder from "
                                 "recording.sequences_dir instead");
    }
    std::string body, err;
    if (!tar_folder(*dir, name, body, err)) return text(500, "cannot archive " + name + ": " + err);
    return http::Response{200,
                          "application/x-tar",
                          std::move(body),
                          {{"Content-Disposition", "attachment; filename=\"" + name + ".tar\""}}};
}

http::Response HttpRoutes::live_page() {
    return http::Response{200, "text/html; charset=utf-8", http::live_page_html(), {}};
}

http::Response HttpRoutes::not_found() { return http::Response{404, "text/plain; charset=utf-8", "not found\n", {}}; }

}  // namespace seamtrack::service
