#include "vision/tracking_engine.hpp"

#include <algorithm>
#include <cmath>

namespace seamtrack::vision {

TrackingEngine::TrackingEngine(const DetectorConfig& det, const TrackingConfig& trk)
    : det_cfg_(det), cfg_(trk), detector_(det), tracker_(trk.particles), rng_(det.seed, 0x7472616b) {
    const double y0 = 0.5 * (det.camera.height - 1);
    mu_px_ = det.line_spacing_mm / det.camera.mm_per_px(y0);
    sigma_px_ = std::max(3.0, det.spacing_sigma_rel * mu_px_);
}

void TrackingEngine::reset() {
    mode_ = EngineMode::kDetecting;
    tracker_ = ParticleTracker(cfg_.particles);
    poor_ = since_redetect_ = disagree_ = 0;
}

bool TrackingEngine::seen(const Measurement& m) const {
    return m.found && std::min(m.confidence[0], m.confidence[1]) >= cfg_.accept_conf;
}

bool TrackingEngine::agrees(const LinePairModel& a, const LinePairModel& b) const {
    const double y = 0.5 * (det_cfg_.camera.height - 1);
    return std::abs(a.x(0, y) - b.x(0, y)) <= cfg_.agree_px && std::abs(a.x(1, y) - b.x(1, y)) <= cfg_.agree_px;
}

Measurement TrackingEngine::from_track(const cv::Mat& gray, std::uint64_t frame_id, double travel_mm,
                                       StageTimes& times) {
    // Fig. 3: predict, weigh on this frame's edges, estimate, resample; then the narrowed search.
    rng_.reseed(det_cfg_.seed ^ 0x9e3779b97f4a7c15ull, frame_id);
    LinePairModel moved;
    {
        StageSpan span(clock_, times, Stage::kFilter);
        tracker_.predict(det_cfg_.camera, travel_mm, rng_);
        moved = tracker_.mean();  // motion model alone
    }
    // Edges only near the prediction: the search range, the refit windows and the
    // likelihood kernel all stay within this margin.
    {
        StageSpan span(clock_, times, Stage::kEdges);
        if (!detector_.prepare(gray, frame_id, tracker_.mean(), cfg_.max_search_px + 24.0)) return Measurement{};
    }
    TrackEstimate est;
    {
        StageSpan span(clock_, times, Stage::kFilter);
        const EdgeImage& e2 = detector_.half_edges();
        map_.build(e2, tracker_.mean(), det_cfg_.camera.width, det_cfg_.camera.height, 4.0f * e2.threshold());
        est = tracker_.update(map_, mu_px_ * std::sqrt(1 + tracker_.mean().b * tracker_.mean().b), sigma_px_, rng_);
    }
    SearchPrior prior;
    prior.model = est.model;
    prior.offset_range_px =
        std::clamp(3.0 * std::max(est.sd_u_px, est.sd_w_px), cfg_.min_search_px, cfg_.max_search_px);
    Measurement m;
    {
        StageSpan span(clock_, times, Stage::kSearch);
        m = detector_.detect_prepared(gray, frame_id, prior);
    }
    // A line that moved further than the motion model allows while its own evidence is poor
    // is not followed (it slid onto something else): report the prediction, unsure.
    if (m.found) {
        const double H = det_cfg_.camera.height;
        for (int line = 0; line < 2; ++line) {
            double jump = 0;
            for (double y : {0.0, 0.5 * (H - 1), H - 1.0})
                jump = std::max(jump, std::abs(m.model.x(line, y) - est.model.x(line, y)));
            if (m.confidence[line] < cfg_.accept_conf && jump > cfg_.jump_px) {
                m.model = est.model;
                m.confidence = {std::min(m.confidence[0], 0.3), std::min(m.confidence[1], 0.3)};
                break;
            }
        }
    }
    // Seen well but ambiguous (a coherent rival right beside a line): the measurement cannot
    // say which is the line, the track can. Hold the line where the motion model puts it,
    // without letting this frame's evidence pull the cloud towards the rival.
    if (m.found && std::min(m.support[0], m.support[1]) >= cfg_.accept_conf &&
        std::min(m.confidence[0], m.confidence[1]) < cfg_.accept_conf) {
        tracker_.recentre(moved);
        m.model = moved;
        held_ = true;
    }
    if (!m.found) {
        // Nothing could be placed: report the prediction, honestly unsure.
        m.found = true;
        m.model = est.model;
        m.confidence = {0.0, 0.0};
    }
    return m;
}

Measurement TrackingEngine::process(const cv::Mat& gray, std::uint64_t frame_id, double travel_mm,
                                    const StageClock* clock) {
    clock_ = clock;
    StageTimes times{};
    if (travel_mm < 0) travel_mm = cfg_.travel_mm_per_frame;
    held_ = false;
    ++stats_.frames;
    Measurement out;
    if (mode_ == EngineMode::kTracking) {
        ++since_redetect_;
        if (since_redetect_ >= cfg_.redetect_every) {
            // Periodic full re-detection, in place of the narrowed search on this frame (so it
            // costs one detection, not two). One that agrees with the prediction is the
            // measurement; a confident one that disagrees must repeat before it wins over a
            // healthy track; over a poor track it wins at once.
            since_redetect_ = 0;
            ++stats_.redetections;
            rng_.reseed(det_cfg_.seed ^ 0x9e3779b97f4a7c15ull, frame_id);
            tracker_.predict(det_cfg_.camera, travel_mm, rng_);
            Measurement d;
            {
                StageSpan span(clock_, times, Stage::kDetect);
                d = detector_.detect(gray, frame_id);
            }
            const bool track_healthy = poor_ == 0;
            if (!seen(d) || agrees(d.model, tracker_.mean())) {
                disagree_ = 0;
                out = d;
                if (!seen(d)) {  // nothing better than the prediction this frame
                    out.found = true;
                    out.model = tracker_.mean();
                    out.confidence = {std::min(d.confidence[0], 0.3), std::min(d.confidence[1], 0.3)};
                }
            } else if (!track_healthy || ++disagree_ >= cfg_.disagree_to_switch) {
                out = d;
                tracker_.init(d.model, det_cfg_.camera.height, rng_);
                ++stats_.relocks;
                disagree_ = 0;
            } else {
                out.found = true;  // keep the track, but do not claim it this frame
                out.model = tracker_.mean();
                out.confidence = {0.3, 0.3};
            }
        } else {
            out = from_track(gray, frame_id, travel_mm, times);
        }
        if (seen(out)) {
            tracker_.recentre(out.model);
            poor_ = 0;
        } else if (held_) {
            ++stats_.held;  // well seen but ambiguous: the track stays, unasserted
            poor_ = 0;
        } else if (++poor_ >= cfg_.lost_after) {
            mode_ = EngineMode::kLost;
            poor_ = 0;
        } else if (out.found) {
            // Partly seen (e.g. the groove under the flame): follow what was measured.
            tracker_.recentre(out.model);
        }
    } else {
        if (mode_ == EngineMode::kLost) ++stats_.redetections;
        {
            StageSpan span(clock_, times, Stage::kDetect);
            out = detector_.detect(gray, frame_id);
        }
        if (seen(out)) {
            tracker_.init(out.model, det_cfg_.camera.height, rng_);
            mode_ = EngineMode::kTracking;
            poor_ = since_redetect_ = disagree_ = 0;
        }
    }
    out.mode = mode_;
    out.stage_ms = times;
    clock_ = nullptr;
    switch (mode_) {
        case EngineMode::kDetecting: ++stats_.frames_detecting; break;
        case EngineMode::kTracking: ++stats_.frames_tracking; break;
        case EngineMode::kLost: ++stats_.frames_lost; break;
    }
    return out;
}

}  // namespace seamtrack::vision
