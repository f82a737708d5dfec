#include "service/daemon/http_routes.hpp"

#include <cmath>
#include <utility>

#include <nlohmann/json.hpp>

#include "protocol/server.hpp"
#include "service/daemon/metrics.hpp"
#include "service/daemon/pipeline.hpp"
#include "service/daemon/snapshot_recorder.hpp"
#include "service/daemon/snapshot_render.hpp"
#include "service/daemon/status_json.hpp"

namespace seamtrack::service {

HttpRoutes::HttpRoutes(RouteSources sources) : src_(std::move(sources)) {}

double HttpRoutes::uptime_s() const {
    return std::chrono::duration<double>(src_.clock->now() - src_.started).count();
}

http::Response HttpRoutes::handle(const http::Request& r) {
    src_.metrics.http_request();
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

http::Response HttpRoutes::live_page() {
    return http::Response{200, "text/html; charset=utf-8", http::live_page_html(), {}};
}

http::Response HttpRoutes::not_found() { return http::Response{404, "text/plain; charset=utf-8", "not found\n", {}}; }

}  // namespace seamtrack::service
