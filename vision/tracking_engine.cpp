#include "vision/tracking_engine.hpp"

#include "vision/confidence_model.hpp"
#include "vision/internal/particle_tracker.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

namespace seamtrack::vision {

namespace {
double min_conf(const Measurement& m) { return std::min(m.confidence[0], m.confidence[1]); }
// Per line, the gate's score (vision/confidence_model.hpp): candidates that do not assert are
// ranked by the evidence, not by their calibrated probabilities, which sit at the withheld cap.
double score(const Measurement& m, int line) { return gate_score(m.features[static_cast<std::size_t>(line)]); }
// Both lines right, if the two scores were independent chances.
double joint_score(const Measurement& m) { return m.found ? score(m, 0) * score(m, 1) : 0.0; }
// `a` is more likely right than `b` by more than `margin`: on the chance that both lines are
// right, and where that does not separate them (e.g. the groove unsure under the flame in
// both), on the expected number of right lines.
bool more_likely(const Measurement& a, const Measurement& b, double margin) {
    const double ja = joint_score(a), jb = joint_score(b);
    if (std::abs(ja - jb) > margin) return ja > jb;
    const double sa = a.found ? score(a, 0) + score(a, 1) : 0.0;
    const double sb = b.found ? score(b, 0) + score(b, 1) : 0.0;
    return sa > sb + margin;
}
// The line with the lower confidence, and a line's coverage (the share of its rows it is seen on).
int weaker_line(const Measurement& m) { return m.confidence[0] <= m.confidence[1] ? 0 : 1; }
double coverage(const Measurement& m, int line) { return m.features[static_cast<std::size_t>(line)][kCoverageFeature]; }
// The lower of a pair's two confidences as a frame-wide detection would give them. A
// narrowed search's `tracked` and `moved_px` features shift a withheld line's probability by
// what running tracks showed on the training set (vision/confidence_coefficients.inc: the
// `tracked` weight alone is a factor of about 100 in odds), which a pair with no track yet
// has not shown (TrackingConfig::rank_pending_frame_wide).
double frame_wide_rank(const Measurement& m) {
    if (!m.found) return -1.0;
    double r = 1.0;
    for (std::size_t line = 0; line < 2; ++line) {
        if (!(m.confidence[line] > 0)) return 0.0;  // a line wholly off the image stays at 0
        ConfidenceFeatures f = m.features[line];
        f[kTrackedFeature] = 0.0;
        f[kMovedFeature] = 0.0;
        r = std::min(r, calibrated_confidence(f));
    }
    return r;
}
}  // namespace

TrackingEngine::TrackingEngine(const DetectorConfig& det, const TrackingConfig& trk)
    : det_cfg_(det),
      cfg_(trk),
      detector_(det),
      tracker_(std::make_unique<ParticleTracker>(trk.particles)),
      map_(std::make_unique<LikelihoodMap>()),
      rng_(det.seed, 0x7472616b) {
    const double y0 = 0.5 * (det.camera.height - 1);
    mu_px_ = det.line_spacing_mm / det.camera.mm_per_px(y0);
    sigma_px_ = std::max(3.0, det.spacing_sigma_rel * mu_px_);
    px_scale_ = std::max(1.0, det.camera.width / 768.0);
}

TrackingEngine::~TrackingEngine() = default;

void TrackingEngine::reset() {
    mode_ = EngineMode::kDetecting;
    *tracker_ = ParticleTracker(cfg_.particles);
    poor_ = since_redetect_ = disagree_ = spacing_disagree_ = 0;
    lik_ref_valid_ = false;
    pending_valid_ = false;
    pending_run_ = 0;
    rival_run_ = 0;
    switch_to_rival_ = false;
}

EngineState TrackingEngine::save_state() const {
    EngineState s;
    s.mode = mode_;
    s.stats = stats_;
    s.poor = poor_;
    s.since_redetect = since_redetect_;
    s.disagree = disagree_;
    s.spacing_disagree = spacing_disagree_;
    s.change_over_healthy = change_over_healthy_;
    s.lik_ref = lik_ref_;
    s.lik_ref_valid = lik_ref_valid_;
    s.pending_valid = pending_valid_;
    s.pending_supported = pending_supported_;
    s.pending_run = pending_run_;
    s.pending = pending_;
    s.rival_run = rival_run_;
    s.rival_off = rival_off_;
    s.rng = rng_.state();
    s.tracker = tracker_->save();
    return s;
}

bool TrackingEngine::restore_state(const EngineState& s) {
    ParticleTracker t(cfg_.particles);
    if (!t.restore(s.tracker)) return false;
    *tracker_ = std::move(t);
    mode_ = s.mode;
    stats_ = s.stats;
    poor_ = s.poor;
    since_redetect_ = s.since_redetect;
    disagree_ = s.disagree;
    spacing_disagree_ = s.spacing_disagree;
    change_over_healthy_ = s.change_over_healthy;
    lik_ref_ = s.lik_ref;
    lik_ref_valid_ = s.lik_ref_valid;
    pending_valid_ = s.pending_valid;
    pending_supported_ = s.pending_supported;
    pending_run_ = s.pending_run;
    pending_ = s.pending;
    rival_run_ = s.rival_run;
    rival_off_ = s.rival_off;
    switch_to_rival_ = false;
    rng_.set_state(s.rng);
    return true;
}

bool TrackingEngine::seen(const Measurement& m) const { return m.found && min_conf(m) >= cfg_.accept_conf; }

double TrackingEngine::max_offset_diff(const LinePairModel& a, const LinePairModel& b) const {
    const double y = 0.5 * (det_cfg_.camera.height - 1);
    return std::max(std::abs(a.x(0, y) - b.x(0, y)), std::abs(a.x(1, y) - b.x(1, y)));
}

bool TrackingEngine::spacing_differs(const LinePairModel& a, const LinePairModel& b, double px, double share) const {
    // At the top, middle and bottom rows: a line may be outside the image at some of them,
    // and a model that only the visible rows constrain may differ at the others.
    const double H = det_cfg_.camera.height;
    for (double y : {0.0, 0.5 * (H - 1), H - 1.0}) {
        const double wa = a.x(1, y) - a.x(0, y), wb = b.x(1, y) - b.x(0, y);
        if (std::abs(wa - wb) > std::max(px, share * std::abs(wb))) return true;
    }
    return false;
}

bool TrackingEngine::spacing_jumps(const LinePairModel& a, const LinePairModel& b) const {
    return spacing_differs(a, b, cfg_.spacing_jump_px * px_scale_, cfg_.spacing_jump_share);
}

bool TrackingEngine::agrees(const LinePairModel& a, const LinePairModel& b, double px) const {
    return max_offset_diff(a, b) <= px * px_scale_;
}

bool TrackingEngine::repeats(const LinePairModel& now, const LinePairModel& before) const {
    return max_offset_diff(now, before) <= cfg_.max_search_px * px_scale_ &&
           !spacing_differs(now, before, cfg_.agree_px * px_scale_, 0.0);
}

void TrackingEngine::start_track(const LinePairModel& m, double surprise_px) {
    tracker_->init(m, det_cfg_.camera.height, rng_, surprise_px);
    lik_ref_valid_ = false;
}

Measurement TrackingEngine::full_detection(const cv::Mat& gray, std::uint64_t frame_id, StageTimes& times) {
    StageSpan span(clock_, times, Stage::kDetect);
    ++stats_.redetections;
    return detector_.detect(gray, frame_id);
}

bool TrackingEngine::filter_on_frame(const cv::Mat& gray, std::uint64_t frame_id, const LinePairModel& predicted,
                                     double margin_px, StageTimes& times, TrackEstimate& est) {
    bool usable;
    {
        StageSpan span(clock_, times, Stage::kEdges);
        usable = detector_.prepare(gray, frame_id, predicted, margin_px);
    }
    if (!usable) return false;  // not a frame of this camera: nothing to measure or detect
    StageSpan span(clock_, times, Stage::kFilter);
    const EdgeImage& e2 = detector_.half_edges();
    map_->build(e2, predicted, det_cfg_.camera.width, det_cfg_.camera.height, 4.0f * e2.threshold(),
                cfg_.particles.score_row_step);
    est = tracker_->update(*map_, mu_px_ * std::sqrt(1 + predicted.b * predicted.b), sigma_px_, rng_);
    return true;
}

bool TrackingEngine::check_track(const Measurement& m, const TrackEstimate& est, const LinePairModel& predicted,
                                 double range_px) {
    diag_.log_lik = est.best_log_lik;
    diag_.log_lik_ref = lik_ref_valid_ ? lik_ref_ : est.best_log_lik;
    // The evidence under the cloud fell well below its recent level: the lines left it.
    diag_.likelihood_drop = lik_ref_valid_ && est.best_log_lik < lik_ref_ - cfg_.likelihood_drop;
    // The search stopped at (or the fit moved beyond) the edge of its range: the lines may be
    // further away than the range let it look.
    diag_.at_edge = false;
    bool jumped = false;
    if (!m.found) return jumped;
    const double H = det_cfg_.camera.height, W = det_cfg_.camera.width;
    for (int line = 0; line < 2; ++line) {
        // (Measured against the cloud's estimate, or against the motion model's prediction:
        // the cloud weighs edges, and on a wide engraved groove it may sit on one of its two
        // edges while the measurement is its centre, where the prediction put it.)
        const double da = std::min(std::abs(m.model.a[line] - est.model.a[line]),
                                   std::abs(m.model.a[line] - predicted.a[line]));
        diag_.at_edge = diag_.at_edge || da >= cfg_.edge_share * range_px;
        // At the top, middle and bottom rows where the measured line is in the image: beyond
        // the image edge only the visible rows constrain the model, and its extrapolation
        // there is no move (a calibration line leaving the image at a corner, seed 2's sweep
        // sequence 179). With the line in none of them, all three.
        double jump = 0, jump_all = 0;
        bool in_view = false;
        for (double y : {0.0, 0.5 * (H - 1), H - 1.0}) {
            const double x = m.model.x(line, y);
            const double d = std::abs(x - est.model.x(line, y));
            jump_all = std::max(jump_all, d);
            if (cfg_.jump_width_share > 0 && x >= 0 && x <= W - 1) {
                jump = std::max(jump, d);
                in_view = true;
            }
        }
        if (!in_view) jump = jump_all;
        // A line that moved further than the motion model allows while its own evidence is
        // poor is not followed (it slid onto something else). Within a wide line's own width
        // the cloud is no reference (TrackingConfig::jump_width_share).
        const double allowed =
            cfg_.jump_px * px_scale_ + cfg_.jump_width_share * m.half_width_px[static_cast<std::size_t>(line)];
        jumped = jumped || (m.confidence[line] < cfg_.accept_conf && jump > allowed);
    }
    return jumped;
}

Measurement TrackingEngine::from_track(const cv::Mat& gray, std::uint64_t frame_id, StageTimes& times,
                                       const Measurement* detection, Source& source) {
    // Fig. 3 after the prediction: weigh on this frame's edges, estimate, resample; then the
    // narrowed search. Edges only near the prediction: the search range, the refit windows
    // and the likelihood kernel all stay within the margin.
    const LinePairModel predicted = tracker_->prediction();
    source = Source::kMeasured;
    // Search range: the cloud's spread, widened by how wrong the motion model was lately. This
    // frame's evidence can only narrow the cloud, so the predicted cloud bounds it.
    const double lo = cfg_.min_search_px * px_scale_, hi = cfg_.max_search_px * px_scale_;
    const double surprise = std::max(0.0, tracker_->surprise_px() - cfg_.surprise_floor_px * px_scale_);
    const auto range_for = [&](double spread) {
        return std::clamp(std::max(lo, 3.0 * spread) + cfg_.search_surprise_gain * surprise, lo, hi);
    };
    const double max_range = range_for(tracker_->predicted_spread_px());
    TrackEstimate est;
    if (!filter_on_frame(gray, frame_id, predicted, max_range + 24.0, times, est)) {
        source = Source::kPredicted;
        return Measurement{};
    }
    SearchPrior prior;
    prior.model = est.model;
    prior.offset_range_px = std::min(max_range, range_for(std::max(est.sd_u_px, est.sd_w_px)));
    Measurement m;
    {
        StageSpan span(clock_, times, Stage::kSearch);
        m = detector_.detect_prepared(gray, frame_id, prior);
    }

    diag_.tracked = m;
    // ---- Did the track lose the lines on this frame? Cheap checks first. ----
    diag_.search_range_px = prior.offset_range_px;
    // The measurement changed the spacing (the lines are parallel on the plate: it moves
    // slowly): one line slid onto another edge of its structure (TrackingConfig::spacing_jump_px).
    const bool slid = m.found && spacing_jumps(m.model, predicted);
    const bool jumped = check_track(m, est, predicted, prior.offset_range_px) || slid;
    if (seen(m) && !slid && !diag_.likelihood_drop && !diag_.at_edge) {
        lik_ref_ = lik_ref_valid_ ? 0.7 * lik_ref_ + 0.3 * est.best_log_lik : est.best_log_lik;
        lik_ref_valid_ = true;
        spacing_disagree_ = 0;
        return m;
    }
    return rescue(gray, frame_id, times, detection, m, predicted, jumped, slid, source);
}

Measurement TrackingEngine::rescue(const cv::Mat& gray, std::uint64_t frame_id, StageTimes& times,
                                   const Measurement* detection, const Measurement& m, const LinePairModel& predicted,
                                   bool jumped, bool slid, Source& source) {
    // ---- Lost (or in doubt): re-detect on this same frame. ----
    Measurement d;
    if (detection) {
        d = *detection;
    } else {
        ++stats_.rescues;
        d = full_detection(gray, frame_id, times);
    }
    // A spacing change (this frame's measurement slid, or the detection sits at another
    // spacing while the measurement still finds the pair) that starts over a healthy track (seen
    // on the frame before) must repeat on consecutive frames before it is believed
    // (TrackingConfig::spacing_jump_px): until then the changed result is no candidate, so
    // neither its position nor its confidence reaches the output or the track. Over a poor
    // track there is no spacing to defend, and a sure detection wins at once; this frame's
    // own measurement that slid must still repeat (a fresh track does not know the lateral
    // speed yet and lags a fast groove; its narrowed search then lands on the structure's
    // other edge where a spacing prior 10% off puts it, and asserts it).
    const bool d_jumps = seen(d) && m.found && spacing_jumps(d.model, predicted);
    const bool change = (slid && seen(m)) || d_jumps;
    bool confirmed = false;
    if (change) {
        if (spacing_disagree_ == 0) change_over_healthy_ = poor_ == 0;
        const bool must_repeat = change_over_healthy_ || !d_jumps;
        confirmed = !must_repeat || ++spacing_disagree_ >= cfg_.disagree_to_switch;
    }
    if (!change || confirmed) spacing_disagree_ = 0;
    if (d_jumps && !confirmed) d = Measurement{};
    if (seen(d)) {
        diag_.rescued = true;
        source = Source::kDetected;
        return d;
    }
    if (seen(m) && (!slid || confirmed)) return m;  // in doubt, but detection has nothing better
    return most_likely(gray, frame_id, predicted, m, d, jumped, source);
}

Measurement TrackingEngine::most_likely(const cv::Mat& gray, std::uint64_t frame_id, const LinePairModel& predicted,
                                        const Measurement& m, const Measurement& d, bool jumped, Source& source) {
    // Neither is sure: report whichever is most likely right, by the detector's confidences
    // (one model for all three, so they compare): the motion model's prediction, assessed on
    // this frame; this frame's measurement, unless a poorly seen line slid away from the
    // prediction; the detection. Ties go to the prediction, then the measurement: with a
    // coherent rival right beside a line nobody can assert anything, and the track stays where
    // the motion model puts it, without letting the rival pull the cloud.
    Measurement out = detector_.assess(gray, frame_id, predicted);
    out.model = predicted;
    out.found = true;
    // Held (the track stays) when the lines are there but ambiguous: this frame's measurement or
    // the detection saw a well supported pair and could not assert it.
    const bool ambiguous = (m.found && min_support(m) >= cfg_.accept_conf) ||
                           (d.found && min_support(d) >= cfg_.accept_conf);
    source = ambiguous ? Source::kHeld : Source::kPredicted;
    if (m.found && !jumped && more_likely(m, out, cfg_.prefer_margin)) {
        out = m;  // e.g. the groove under the flame, carried by the calibration line
        source = Source::kMeasured;
    }
    // An unsure detection at another spacing is no candidate: a sure one must repeat before it
    // is believed (rescue()), and this one would carry the cloud onto the other edge unchecked.
    // Nor is one beyond twice the search range of a track seen or held on the frame before:
    // the lines do not move that far in a frame, so it is another structure.
    const bool far = max_offset_diff(d.model, predicted) > 2.0 * cfg_.max_search_px * px_scale_;
    // Where the gate's scores are a near tie, the calibrated confidences may still separate
    // them: a detection both of whose lines sit at the withheld cap (probably right, not
    // asserted) beats a track that slid onto another structure after a fast lateral move.
    const bool surer = d.found && min_conf(d) > min_conf(out) + cfg_.prefer_conf_margin;
    const bool refused = d.found && (spacing_jumps(d.model, predicted) || (far && poor_ == 0));
    if (d.found && !refused && (more_likely(d, out, cfg_.prefer_margin) || surer)) {
        out = d;
        source = Source::kDetected;
        return out;
    }
    // A refused detection beyond twice the search range (another pair, not another edge of a
    // line's structure or a scratch beside it, where ties go to the track), with one line sure,
    // no less likely than what the track reports, that repeats on rival_to_switch frames in a
    // row: the frame-wide view keeps finding that pair while the track cannot assert its own,
    // so it relocks there (TrackingConfig::rival_to_switch).
    const bool one_sure = d.found && std::max(d.confidence[0], d.confidence[1]) >= cfg_.accept_conf;
    // The calibrated comparison ranks nothing where the track's unsure line has no pixel of its
    // own (TrackingConfig::unseen_coverage) and the rival sees something of both of its lines.
    const int weak = weaker_line(out);
    const bool out_unseen = coverage(out, weak) < cfg_.unseen_coverage;
    const bool d_seen = d.found && std::min(coverage(d, 0), coverage(d, 1)) >= cfg_.rival_seen_coverage;
    // Nor is a detection a rival whose groove may be the far edge of the track's own bevel: the
    // barely seen edge it reports as the groove's alternative (Measurement::groove_alternative_px)
    // is where the track's groove is. It found the track's groove structure, from its other side.
    const double ym = 0.5 * (det_cfg_.camera.height - 1);
    const bool own_structure =
        cfg_.alternative_is_own && d.found && d.groove_alternative_px != 0 &&
        std::abs(d.model.x(1, ym) + d.groove_alternative_px - predicted.x(1, ym)) <= cfg_.agree_px * px_scale_;
    if (cfg_.rival_to_switch > 0 && refused && far && one_sure && !own_structure &&
        !more_likely(out, d, cfg_.prefer_margin) &&
        (min_conf(d) + cfg_.prefer_conf_margin >= min_conf(out) || (out_unseen && d_seen))) {
        // The same pair is where it was relative to the track, both lines within agree_px (the
        // track and its rival move with the plate; a detection that wanders is no pair).
        const std::array<double, 2> off = {d.model.x(0, ym) - predicted.x(0, ym),
                                           d.model.x(1, ym) - predicted.x(1, ym)};
        const bool same = rival_before_ > 0 && std::abs(off[0] - rival_off_[0]) <= cfg_.agree_px * px_scale_ &&
                          std::abs(off[1] - rival_off_[1]) <= cfg_.agree_px * px_scale_;
        rival_run_ = same ? rival_before_ + 1 : 1;
        rival_off_ = off;
        // A rival both of whose lines the gate sees, against a track whose unsure line it does
        // not (Measurement::support), relocks sooner (TrackingConfig::rival_clear_to_switch).
        const bool clearer = min_support(d) >= cfg_.rival_clear_support &&
                             out.support[static_cast<std::size_t>(weak)] < cfg_.track_unseen_support;
        const int needed =
            clearer && cfg_.rival_clear_to_switch > 0 ? cfg_.rival_clear_to_switch : cfg_.rival_to_switch;
        if (rival_run_ >= needed) {
            out = d;
            source = Source::kDetected;
            switch_to_rival_ = true;  // a relock (track_frame() hands it to update_track())
            ++stats_.relocks;
            rival_run_ = 0;
        }
    }
    return out;
}

Measurement TrackingEngine::periodic_redetection(const cv::Mat& gray, std::uint64_t frame_id, StageTimes& times,
                                                 Source& source, bool& relocked) {
    // Periodic full re-detection. One that agrees with the prediction is the
    // measurement; otherwise the track measures this frame too, and a confident
    // detection that disagrees with it must do so 3 times in a row before it replaces a
    // healthy track; over a poor track it wins at once.
    const Measurement d = full_detection(gray, frame_id, times);
    if (seen(d) && agrees(d.model, diag_.prediction, cfg_.agree_px)) {
        disagree_ = 0;
        source = Source::kDetected;
        return d;
    }
    Measurement out = from_track(gray, frame_id, times, &d, source);
    // One branch per reason to forget the disagreement, each with its own comment.
    if (source == Source::kDetected) {  // NOLINT(bugprone-branch-clone)
        disagree_ = 0;  // the track failed its checks: the detection is this frame's answer
    } else if (!seen(d)) {
        disagree_ = 0;
    } else if (agrees(d.model, out.model, cfg_.agree_px)) {
        disagree_ = 0;
        out = d;
        source = Source::kDetected;
    } else if (poor_ > 0 || ++disagree_ >= cfg_.disagree_to_switch) {
        out = d;
        source = Source::kDetected;
        relocked = true;
        ++stats_.relocks;
        disagree_ = 0;
    }
    return out;
}

void TrackingEngine::update_track(const Measurement& out, Source source, bool relocked) {
    const LinePairModel& predicted = diag_.prediction;
    if (relocked) {  // a confident re-detection or a repeating rival: a new track there
        start_track(out.model);
        poor_ = 0;
        return;
    }
    if (seen(out)) {
        poor_ = 0;
        // A detection far from the prediction is a new track (the lines were lost), which
        // searches wide on its first frames; one within twice the search bound is the same
        // lines moving faster than predicted (a reversal of a quick correction is twice its
        // speed off): the velocity learns from it.
        const double off = max_offset_diff(out.model, predicted);
        if (source == Source::kDetected && off > 2.0 * cfg_.max_search_px * px_scale_)
            start_track(out.model, std::min(off, cfg_.max_search_px * px_scale_));
        else
            tracker_->observe(out.model);
    } else if (source == Source::kHeld) {
        ++stats_.held;  // well seen but ambiguous: the track stays, unasserted
        poor_ = 0;
        tracker_->coast(predicted);
    } else {
        // Probably right though unsure (a calibration line seen on a fifth of its rows beside
        // a sure groove): dropping it after lost_after such frames handed the frame to
        // detection alone, which placed that line worse. Not counted as a poor frame, nor as a
        // good one: over a poor track a detection still wins at once (rescue(), most_likely()).
        const bool probably_right = source != Source::kDetected && out.found && min_conf(out) >= cfg_.keep_conf;
        if (!probably_right && ++poor_ >= cfg_.lost_after) {
            mode_ = EngineMode::kLost;
            poor_ = 0;
        } else if (out.found) {
            // Partly seen (e.g. the groove under the flame): follow what was measured. Only a
            // sure line teaches the velocity, and only its lateral part: on a quick lateral
            // reversal seen through one line, a velocity that only decayed carried the
            // prediction on the wrong way, beyond the narrowed search of the next frame.
            const int sure = out.confidence[0] >= cfg_.accept_conf ? 0 : out.confidence[1] >= cfg_.accept_conf ? 1 : -1;
            tracker_->coast(out.model, sure);
        } else {
            tracker_->coast(predicted);
        }
    }
}

Measurement TrackingEngine::track_frame(const cv::Mat& gray, std::uint64_t frame_id, double travel_mm,
                                        StageTimes& times) {
    rng_.reseed(det_cfg_.seed ^ 0x9e3779b97f4a7c15ull, frame_id);
    {
        StageSpan span(clock_, times, Stage::kFilter);
        tracker_->predict(det_cfg_.camera, travel_mm, rng_);
    }
    diag_ = TrackDiagnostics{};
    diag_.prediction = tracker_->prediction();
    rival_before_ = std::exchange(rival_run_, 0);
    Source source = Source::kMeasured;
    bool relocked = false;
    Measurement out;
    if (++since_redetect_ >= cfg_.redetect_every) {
        since_redetect_ = 0;
        out = periodic_redetection(gray, frame_id, times, source, relocked);
    } else {
        out = from_track(gray, frame_id, times, nullptr, source);
        if (diag_.rescued) ++stats_.rescued;
    }
    if (std::exchange(switch_to_rival_, false)) relocked = true;
    update_track(out, source, relocked);
    return out;
}

Measurement TrackingEngine::acquire(const cv::Mat& gray, std::uint64_t frame_id, StageTimes& times) {
    Measurement out;
    {
        StageSpan span(clock_, times, Stage::kDetect);
        if (mode_ == EngineMode::kLost) ++stats_.redetections;
        out = detector_.detect(gray, frame_id);
    }
    // The pair waiting for its repeat is one more hypothesis on this frame: where the fresh
    // detection finds another pair and is not sure of it (a line washed out on most rows is a
    // weak peak that the frame-wide search often misses), the pair is searched for again
    // within max_search_px of where it was. It replaces the fresh detection only when the
    // detector ranks it higher (the lower of its two confidences, as verify_hypotheses ranks)
    // by prefer_margin: on a near tie the frame-wide view wins, so that a wrong pair cannot
    // hold itself in place. A sure detection is always kept, as detection alone would report it.
    if (pending_valid_ && !seen(out) && !(out.found && repeats(out.model, pending_))) {
        SearchPrior near;
        near.model = pending_;
        near.offset_range_px = cfg_.max_search_px * px_scale_;
        Measurement again;
        {
            StageSpan span(clock_, times, Stage::kSearch);
            again = detector_.detect(gray, frame_id, near);
        }
        // Where its less sure line has no pixel of its own (coverage under unseen_coverage: its
        // probability is its partner's evidence), the narrowed search's own confidences carry
        // what running tracks showed, and the pair is ranked as a frame-wide detection would
        // rank it (TrackingConfig::rank_pending_frame_wide).
        const bool unseen = again.found && coverage(again, weaker_line(again)) < cfg_.unseen_coverage;
        const double rank_again = cfg_.rank_pending_frame_wide && unseen ? frame_wide_rank(again) : pair_rank(again);
        if (rank_again > pair_rank(out) + cfg_.prefer_margin) out = again;
    }
    // A pair that repeats while unsure starts the track too: well seen (both lines supported:
    // ambiguous, or off the spacing prior) on two frames in a row, or with one line sure on
    // three. Each frame is the one before moved by what the tracker follows (repeats()): a
    // fast lateral correction moves the pair several pixels a frame. What it outputs
    // keeps the detector's own confidence (from the frame-wide or the narrowed search above).
    const bool supported = out.found && min_support(out) >= cfg_.accept_conf;
    const bool one_sure = out.found && std::max(out.confidence[0], out.confidence[1]) >= cfg_.accept_conf;
    const bool same = out.found && pending_valid_ && repeats(out.model, pending_);
    const int run = same ? pending_run_ + 1 : 0;  // earlier frames of this pair, in a row
    const bool repeated = same && ((supported && pending_supported_) || (one_sure && run >= 2));
    if (seen(out) || repeated) {
        start_track(out.model);
        mode_ = EngineMode::kTracking;
        poor_ = since_redetect_ = disagree_ = rival_run_ = 0;
        pending_valid_ = false;
        pending_run_ = 0;
    } else {
        pending_valid_ = supported || one_sure;
        pending_supported_ = supported;
        pending_run_ = pending_valid_ ? run : 0;
        pending_ = out.model;
    }
    return out;
}

Measurement TrackingEngine::process(const cv::Mat& gray, std::uint64_t frame_id, double travel_mm,
                                    const StageClock* clock) {
    clock_ = clock;
    StageTimes times{};
    if (travel_mm < 0) travel_mm = cfg_.travel_mm_per_frame;
    ++stats_.frames;
    Measurement out =
        mode_ == EngineMode::kTracking ? track_frame(gray, frame_id, travel_mm, times) : acquire(gray, frame_id, times);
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
