#include "service/daemon/status_json.hpp"

#include <cmath>

namespace seamtrack::service {

namespace {

nlohmann::json number_or_null(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

double round_to(double v, double step) { return std::isfinite(v) ? std::round(v / step) * step : v; }

const char* mode_name(protocol::Mode m) {
    switch (m) {
        case protocol::Mode::kTracking: return "tracking";
        case protocol::Mode::kLost: return "lost";
        default: return "detecting";
    }
}

}  // namespace

nlohmann::json status_json(const PipelineStatus& s, const StatusContext& ctx) {
    using nlohmann::json;
    json j;
    j["version"] = ctx.version;
    j["uptime_s"] = round_to(ctx.uptime_s, 0.1);
    j["valid"] = s.valid;
    j["age_ms"] = s.last ? json(round_to(s.age_ms, 0.1)) : json(nullptr);
    if (s.last) {
        const protocol::Measurement& m = *s.last;
        j["mode"] = mode_name(m.mode);
        j["frame_id"] = m.frame_id;
        j["sequence"] = m.sequence;
        j["found"] = m.found;
        j["groove"] = {{"offset_mm", s.valid ? number_or_null(round_to(m.groove_offset_mm, 1e-4)) : json(nullptr)},
                       {"confidence", round_to(m.confidence_groove, 1e-4)}};
        j["calibration"] = {
            {"offset_mm", s.valid ? number_or_null(round_to(m.calibration_offset_mm, 1e-4)) : json(nullptr)},
            {"confidence", round_to(m.confidence_calibration, 1e-4)}};
        j["spacing_mm"] = s.valid ? number_or_null(round_to(m.spacing_mm, 1e-4)) : json(nullptr);
        j["heading_deg"] = s.valid ? number_or_null(round_to(m.heading_deg, 1e-4)) : json(nullptr);
        j["curvature_per_m"] = s.valid ? number_or_null(round_to(m.curvature_per_m, 1e-5)) : json(nullptr);
    } else {
        j["mode"] = "starting";
        j["frame_id"] = nullptr;
        j["sequence"] = nullptr;
        j["found"] = false;
        j["groove"] = {{"offset_mm", nullptr}, {"confidence", 0.0}};
        j["calibration"] = {{"offset_mm", nullptr}, {"confidence", 0.0}};
        j["spacing_mm"] = j["heading_deg"] = j["curvature_per_m"] = nullptr;
    }
    j["fps"] = {{"camera", round_to(s.camera_fps, 0.01)}, {"engine", round_to(s.engine_fps, 0.01)}};
    j["latency_ms"] = {{"last", round_to(s.latency_last_ms, 0.001)},
                       {"p50", round_to(s.latency_p50_ms, 0.001)},
                       {"p99", round_to(s.latency_p99_ms, 0.001)}};
    const SourceStats& c = s.camera;
    j["camera"] = {{"kind", ctx.camera_kind},
                   {"description", c.description},
                   {"state", to_string(c.state)},
                   {"connected", c.connected},
                   {"reconnects", c.reconnects},
                   {"frames", c.frames_delivered},
                   {"dropped", c.missing_frames + c.rejected_frames + c.stream_errors},
                   {"missing", c.missing_frames},
                   {"rejected", c.rejected_frames},
                   {"stream_errors", c.stream_errors},
                   {"timeouts", c.timeouts},
                   {"last_error", c.last_error}};
    j["plc"] = {{"clients", ctx.modbus.connections_open},
                {"enabled", ctx.commands.enable},
                {"requests", ctx.modbus.requests_total},
                {"heartbeat", ctx.commands.plc_heartbeat},
                {"travel_speed_mm_s", ctx.commands.travel_speed_mm_s},
                {"expected_spacing_mm", ctx.commands.expected_spacing_x100 / 100.0}};
    j["engine"] = {{"stalled", s.stalled},
                   {"fault", s.fault},
                   {"rejected", s.frames_rejected},
                   {"frames", s.frames_processed},
                   {"superseded", s.frames_superseded},
                   {"redetections", s.engine.redetections},
                   {"relocks", s.engine.relocks},
                   {"plc_redetects", s.plc_redetects},
                   {"expected_spacing_mm", s.expected_spacing_mm}};
    j["job"] = {{"number", s.job}, {"name", s.job_name}, {"mirrored", s.job_mirrored}, {"requested", ctx.commands.job}};
    // The spacing self-check: a calibration warning while mismatch is true.
    const SpacingCheckState& sc = s.spacing;
    const bool judged = sc.ratio > 0;
    j["spacing_check"] = {{"mismatch", sc.mismatch},
                          {"ratio", judged ? json(round_to(sc.ratio, 1e-4)) : json(nullptr)},
                          {"measured_mm", judged ? json(round_to(sc.measured_mm, 1e-4)) : json(nullptr)},
                          {"expected_mm", sc.expected_mm > 0 ? json(sc.expected_mm) : json(nullptr)},
                          {"frames", sc.frames}};
    json h = json::array();
    const SteadyTime now = ctx.now;
    for (const HistorySample& x : s.history) {
        h.push_back({{"t", round_to(std::chrono::duration<double>(x.t - now).count(), 0.01)},
                     {"groove_mm", number_or_null(round_to(x.groove_mm, 1e-4))},
                     {"calibration_mm", number_or_null(round_to(x.calibration_mm, 1e-4))},
                     {"confidence", round_to(x.confidence, 1e-4)},
                     {"valid", x.valid}});
    }
    j["history"] = std::move(h);
    return j;
}

}  // namespace seamtrack::service
