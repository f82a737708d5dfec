#include "service/eval/replay.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <numeric>

#include <opencv2/core.hpp>

#include "dataset/recording.hpp"
#include "service/eval/thread_scope.hpp"
#include "vision/tracking_engine.hpp"

namespace seamtrack::eval {

namespace fs = std::filesystem;

namespace {

constexpr double kOffsetToleranceMm = 1e-3;  // 1 µm

// |a - b|, 0 when both are NaN, infinite when only one is.
double diff(double a, double b) {
    if (std::isnan(a) && std::isnan(b)) return 0;
    if (std::isnan(a) || std::isnan(b)) return INFINITY;
    return std::abs(a - b);
}

}  // namespace

bool ReplayResult::reproduced() const {
    return frames > 0 && mode_matches == frames && found_matches == frames && max_offset_diff_mm <= kOffsetToleranceMm;
}

ReplayResult run_replay(const fs::path& dir, const ReplayOptions& opt) {
    ReplayResult r;
    r.meta = load_meta(dir);
    const DatasetMeta& meta = r.meta;
    check_frame_files(dir, meta);
    const std::vector<RecordedResult> rec = load_results(dir, meta);
    RecordedEngine eng_cfg;
    if (!load_recorded_engine(dir, meta, eng_cfg))
        throw DatasetError((dir / "meta.json").string() + ": not a recording (no key 'recording')");
    const ThreadScope threads(opt.threads);
    vision::TrackingEngine engine(eng_cfg.detector, eng_cfg.tracking);
    const fs::path state_file = dir / kEngineStateFile;
    std::error_code ec;
    if (fs::is_regular_file(state_file, ec)) {
        const vision::EngineState s = parse_engine_state(read_text_file(state_file), state_file.string());
        if (!engine.restore_state(s))
            throw DatasetError(state_file.string() + ": does not fit the engine of meta.json (particle layout)");
        r.start_state = true;
    }
    r.predictions.columns = row_columns(meta.rows);
    r.predictions.has_confidence = true;
    const int n = meta.frames;
    for (int i = 0; i < n; ++i) {
        const RecordedResult& want = rec[static_cast<std::size_t>(i)];
        const cv::Mat img = load_frame(dir, meta, static_cast<std::uint64_t>(i));
        if (want.engine_reset && i > 0) engine.reset();  // frame 0's reset is in the saved state
        const auto t0 = std::chrono::steady_clock::now();
        const vision::Measurement m = engine.process(img, want.engine_frame_id, want.travel_mm);
        r.engine_ms.push_back(
            std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
        ++r.frames;
        const bool mode_ok = want.mode == mode_name(m.mode);
        const bool found_ok = want.found == m.found;
        r.mode_matches += mode_ok ? 1 : 0;
        r.found_matches += found_ok ? 1 : 0;
        double off = 0;
        if (m.found && want.found) {
            for (std::size_t line = 0; line < 2; ++line) off = std::max(off, diff(m.offset_mm[line], want.offset_mm[line]));
        }
        r.max_offset_diff_mm = std::max(r.max_offset_diff_mm, off);
        for (std::size_t line = 0; line < 2; ++line) {
            r.max_confidence_diff = std::max(r.max_confidence_diff, diff(m.confidence[line], want.confidence[line]));
            SeamEntry e;
            e.confidence = std::isnan(m.confidence[line]) ? 0.0 : std::clamp(m.confidence[line], 0.0, 1.0);
            for (std::size_t k = 0; k < meta.rows.size(); ++k) {
                const double x = m.found ? m.model.x(static_cast<int>(line), meta.rows[k]) : NAN;
                e.x.push_back(std::isfinite(x) ? x : NAN);
                if (k < want.x[line].size()) r.max_x_diff_px = std::max(r.max_x_diff_px, diff(e.x.back(), want.x[line][k]));
            }
            r.predictions.entries[{i, static_cast<int>(line)}] = std::move(e);
        }
        const bool asserted = m.found && std::min(m.confidence[0], m.confidence[1]) >= eng_cfg.min_confidence;
        r.valid_consistent += (!want.valid || asserted) ? 1 : 0;
        if (r.first_mismatch < 0 && (!mode_ok || !found_ok || off > kOffsetToleranceMm)) r.first_mismatch = i;
        if (opt.progress) {
            std::fprintf(stderr, "\r%s: frame %d/%d   ", meta.name.c_str(), i + 1, n);
            std::fflush(stderr);
        }
    }
    if (opt.progress) std::fputc('\n', stderr);
    return r;
}

nlohmann::json replay_json(const ReplayResult& r) {
    nlohmann::json j;
    j["recording"] = r.meta.name;
    j["mode"] = "replay";
    j["start_state"] = r.start_state ? "restored" : "fresh engine (no engine_state.json)";
    j["frames"] = r.frames;
    j["mode_matches"] = r.mode_matches;
    j["found_matches"] = r.found_matches;
    j["valid_consistent"] = r.valid_consistent;
    j["max_offset_diff_um"] = std::isfinite(r.max_offset_diff_mm) ? nlohmann::json(r.max_offset_diff_mm * 1000.0)
                                                                   : nlohmann::json("inf");
    j["max_confidence_diff"] = std::isfinite(r.max_confidence_diff) ? nlohmann::json(r.max_confidence_diff)
                                                                     : nlohmann::json("inf");
    j["max_x_diff_px"] = std::isfinite(r.max_x_diff_px) ? nlohmann::json(r.max_x_diff_px) : nlohmann::json("inf");
    j["first_mismatch"] = r.first_mismatch;
    j["reproduced"] = r.reproduced();
    const double sum = std::accumulate(r.engine_ms.begin(), r.engine_ms.end(), 0.0);
    j["engine_ms_mean"] = r.engine_ms.empty() ? 0.0 : sum / static_cast<double>(r.engine_ms.size());
    return j;
}

}  // namespace seamtrack::eval
