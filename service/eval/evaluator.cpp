#include "service/eval/evaluator.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numeric>
#include <stdexcept>

#include <opencv2/core.hpp>

#include "service/eval/thread_scope.hpp"
#include "vision/groove_detector.hpp"
#include "vision/measurement.hpp"
#include "vision/tracking_engine.hpp"

namespace seamtrack::eval {

namespace {

// The frames run: all, or the first --frames.
int frames_to_run(const DatasetMeta& meta, const EvalOptions& opt) {
    int n = meta.frames;
    if (opt.max_frames) {
        if (*opt.max_frames < 1) throw std::invalid_argument("--frames must be >= 1");
        n = std::min(n, *opt.max_frames);
    }
    return n;
}

vision::DetectorConfig detector_config(const DatasetMeta& meta, const EvalOptions& opt) {
    vision::DetectorConfig cfg;
    cfg.camera = meta.camera;
    cfg.line_spacing_mm = meta.line_spacing_mm;
    cfg.torch_row = meta.ref_row;
    cfg.seed = opt.seed;
    return cfg;
}

// Frame i's prediction rows, as score.py reads them.
void add_prediction(SeamTable& predictions, int i, const vision::Measurement& m, const std::vector<int>& rows) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    for (int line = 0; line < 2; ++line) {
        SeamEntry e;
        const double c = m.confidence[static_cast<std::size_t>(line)];
        // A NaN confidence would count as asserted in score.py (min() ignores it): write 0.
        e.confidence = std::isnan(c) ? 0.0 : std::clamp(c, 0.0, 1.0);
        e.x.reserve(rows.size());
        for (int row : rows) {
            const double x = m.found ? m.model.x(line, row) : nan;
            e.x.push_back(std::isfinite(x) ? x : nan);
        }
        predictions.entries[{static_cast<std::int64_t>(i), line}] = std::move(e);
    }
}

// Track mode: the share of frames per engine mode, re-detections and relocks.
void add_tracking_stats(const vision::TrackingEngine& tracker, EvalResult& r) {
    const auto& st = tracker.stats();
    const double nf = std::max<double>(1.0, static_cast<double>(st.frames));
    r.mode_share = {st.frames_detecting / nf, st.frames_tracking / nf, st.frames_lost / nf};
    r.redetections = static_cast<int>(st.redetections);
    r.relocks = static_cast<int>(st.relocks);
}

// Scores the predictions against the truth of the frames run.
Score score_frames_run(const SeamTable& truth, const EvalResult& r) {
    const DatasetMeta& meta = r.meta;
    if (!r.frames_limited) return score(truth, r.predictions, meta.width, meta.mm_per_px_at_ref);
    SeamTable part;
    part.columns = truth.columns;
    for (const auto& [key, e] : truth.entries)
        if (key.first < r.frames_evaluated) part.entries.emplace(key, e);
    return score(part, r.predictions, meta.width, meta.mm_per_px_at_ref);
}

}  // namespace

EvalResult run_eval(const std::filesystem::path& dataset, const EvalOptions& opt) {
    if (opt.mode != "detect" && opt.mode != "track")
        throw std::invalid_argument("unknown mode '" + opt.mode + "' (detect|track)");
    EvalResult r;
    r.meta = load_meta(dataset);
    const SeamTable truth = load_truth(dataset, r.meta);
    check_frame_files(dataset, r.meta);
    const DatasetMeta& meta = r.meta;

    const int n = frames_to_run(meta, opt);
    r.frames_evaluated = n;
    r.frames_limited = n < meta.frames;
    r.seed = opt.seed;
    r.mode_run = opt.mode;

    const ThreadScope threads(opt.threads);
    r.threads = cv::getNumThreads();

    const vision::DetectorConfig cfg = detector_config(meta, opt);
    vision::GrooveDetector detector(cfg);
    // Track mode: the particle-filter engine, its motion driven by the dataset's travel per frame.
    vision::TrackingConfig tcfg;
    if (meta.travel_mm_per_frame > 0) tcfg.travel_mm_per_frame = meta.travel_mm_per_frame;
    vision::TrackingEngine tracker(cfg, tcfg);
    const bool track = opt.mode == "track";

    r.predictions.columns = row_columns(meta.rows);
    r.predictions.has_confidence = true;
    r.engine_ms.reserve(static_cast<std::size_t>(n));
    const int step = std::max(1, n / 200);

    // Plate-frame truth (heading, curvature, offsets at ref_row), when the dataset has it.
    const std::optional<PlateTruthTable> plate_truth = load_plate_truth(dataset, meta);
    std::map<std::int64_t, PlateTruthRow> plate_measured;

    for (int i = 0; i < n; ++i) {
        const auto frame_id = static_cast<std::uint64_t>(i);
        const cv::Mat img = load_frame(dataset, meta, frame_id);  // decoding is not engine time
        vision::Measurement m;
        const auto t0 = std::chrono::steady_clock::now();
        try {
            m = track ? tracker.process(img, frame_id) : detector.detect(img, frame_id);
        } catch (const std::exception& e) {
            throw std::runtime_error("engine failed on " + frame_path(dataset, frame_id).string() + ": " + e.what());
        }
        const auto t1 = std::chrono::steady_clock::now();
        r.engine_ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());

        add_prediction(r.predictions, i, m, meta.rows);
        // What the PLC would act on: the frames asserted valid (both confidences >= 0.5).
        if (m.found && std::min(m.confidence[0], m.confidence[1]) >= 0.5)
            plate_measured[i] = PlateTruthRow{m.offset_mm, m.spacing_mm, m.heading_deg, m.curvature_per_m};
        if (opt.progress && (i % step == 0 || i + 1 == n)) {
            std::fprintf(stderr, "\r%s: frame %d/%d  %.2f ms   ", meta.name.c_str(), i + 1, n, r.engine_ms.back());
            std::fflush(stderr);
        }
    }
    if (opt.progress) std::fputc('\n', stderr);
    if (track) add_tracking_stats(tracker, r);
    if (plate_truth) r.plate = score_plate(*plate_truth, plate_measured);
    r.score = score_frames_run(truth, r);
    return r;
}

nlohmann::json summary_json(const EvalResult& r) {
    nlohmann::json j = to_json(r.score);
    j["dataset"] = r.meta.name;
    j["mode"] = r.mode_run;
    if (!r.mode_note.empty()) {
        j["mode_requested"] = "track";
        j["mode_note"] = r.mode_note;
    }
    if (r.mode_run == "track") {
        j["share_detecting"] = r.mode_share[0];
        j["share_tracking"] = r.mode_share[1];
        j["share_lost"] = r.mode_share[2];
        j["redetections"] = r.redetections;
        j["relocks"] = r.relocks;
    }
    if (r.plate) j["plate"] = to_json(*r.plate);
    j["threads"] = r.threads;
    j["seed"] = r.seed;
    j["frames_evaluated"] = r.frames_evaluated;
    j["frames_limited"] = r.frames_limited;
    const double sum = std::accumulate(r.engine_ms.begin(), r.engine_ms.end(), 0.0);
    const double mean = r.engine_ms.empty() ? 0.0 : sum / static_cast<double>(r.engine_ms.size());
    j["engine_ms_p50"] = finite_or_null(percentile(r.engine_ms, 0.5));
    j["engine_ms_p99"] = finite_or_null(percentile(r.engine_ms, 0.99));
    j["engine_ms_mean"] = finite_or_null(mean);
    j["engine_ms_max"] =
        finite_or_null(r.engine_ms.empty() ? 0.0 : *std::max_element(r.engine_ms.begin(), r.engine_ms.end()));
    j["engine_fps"] = finite_or_null(mean > 0 ? 1000.0 / mean : std::numeric_limits<double>::infinity());
    return j;
}

}  // namespace seamtrack::eval
