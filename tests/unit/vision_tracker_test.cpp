// The particle filter and the engine's modes on generated sequences with known truth.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <functional>

#include <opencv2/imgproc.hpp>

#include "sim/scene_generator.hpp"
#include "vision/internal/particle_tracker.hpp"
#include "vision/tracking_engine.hpp"
#include "tests/support/sweep_scenes.hpp"
#include "tests/support/vision_scenes.hpp"

using namespace seamtrack::vision;
using seamtrack::test::centred_camera;
using seamtrack::test::detector_config_for;
using seamtrack::test::pair_asserted;
using seamtrack::test::sweep_scene;
using seamtrack::test::SweepScene;

namespace {

SceneSpec spec(double pitch = 6) {
    SceneSpec s;
    s.camera = centred_camera(640, 480, pitch);
    s.rust = 0.4; s.scratches = 0.4; s.glare = 0.3;
    return s;
}

// spec() without its distractors (rust, scratches, glare).
SceneSpec plain_spec(double pitch) {
    SceneSpec s = spec(pitch);
    s.rust = 0; s.scratches = 0; s.glare = 0;
    return s;
}

// Over every 4th row, as the scorer reads the datasets.
double mean_error(const LinePairModel& m, const SceneFrame& f, int line) {
    return seamtrack::test::mean_error(m, f, line, 4);
}

// A tracking engine for `s` with detector configuration `cfg`, told the plate's travel per
// frame (as the PLC's travel speed reaches it); the rest of TrackingConfig as it comes.
TrackingEngine engine_told_the_travel(const SceneSpec& s, const DetectorConfig& cfg) {
    TrackingConfig tc;
    tc.travel_mm_per_frame = s.travel_mm_per_frame;
    return TrackingEngine(cfg, tc);
}

// The same with the scene's own spacing as the prior.
TrackingEngine engine_told_the_travel(const SceneSpec& s) { return engine_told_the_travel(s, detector_config_for(s)); }

// The scorer's tolerance at this frame width (score.py: 2 px, scaled by width / 768 above 768).
double scorer_tol(const SceneSpec& s) { return 2.0 * std::max(1.0, s.camera.width / 768.0); }

// Both lines of `m` within `tol` of the truth on this frame, as the scorer counts it (every
// 4th row).
bool both_right(const LinePairModel& m, const SceneFrame& f, double tol) {
    return mean_error(m, f, kCalibration) <= tol && mean_error(m, f, kGroove) <= tol;
}

// Runs `eng` over frames 0 .. frames-1 of `gen`: from frame `from` on, both lines
// within 1 px of the truth on every frame. Returns how many frames it tracked.
int track_within_a_pixel(TrackingEngine& eng, const SceneGenerator& gen, int frames, int from) {
    int tracked = 0;
    for (int n = 0; n < frames; ++n) {
        const SceneFrame f = gen.render(n);
        const Measurement m = eng.process(f.image, n);
        if (n >= from) {
            EXPECT_LT(mean_error(m.model, f, kCalibration), 1.0) << "frame " << n;
            EXPECT_LT(mean_error(m.model, f, kGroove), 1.0) << "frame " << n;
        }
        tracked += m.mode == EngineMode::kTracking;
    }
    return tracked;
}

// A TrackingEngine with `tc`, told the plate's travel, over frames 0..29 of a sweep
// sequence's scene with its own prior spacing: the frames with both lines right (the
// scorer's tolerance), the frames asserted while wrong, and the frames spent lost.
struct SweepTracking {
    int right = 0, wrong_asserted = 0, lost = 0, relocks = 0;
};
SweepTracking track_sweep_scene(const SweepScene& sc, TrackingConfig tc) {
    const double tol = scorer_tol(sc.spec);
    SceneGenerator gen(sc.spec, sc.seed);
    tc.travel_mm_per_frame = sc.spec.travel_mm_per_frame;
    TrackingEngine eng(sc.detector, tc);
    SweepTracking r;
    for (int n = 0; n < 30; ++n) {
        const SceneFrame f = gen.render(n);
        const Measurement m = eng.process(f.image, n);
        const bool ok = both_right(m.model, f, tol);
        r.right += ok;
        r.wrong_asserted += !ok && pair_asserted(m);
    }
    r.lost = static_cast<int>(eng.stats().frames_lost);
    r.relocks = static_cast<int>(eng.stats().relocks);
    return r;
}

// The same scene with the detector's second look at a groove the 1/4-level step moved onto
// an unseen structure switched off (DetectorConfig::verify_unmoved_below_support): since it,
// detection alone handles some of the scenes a tracker rule was tested on, and the tests run
// their rule on the detector they were written against as well as on the engine as configured.
SweepScene without_unmoved_groove_check(SweepScene sc) {
    sc.detector.verify_unmoved_below_support = 0;
    return sc;
}

// Detection alone (one GrooveDetector) over frames 0..29 of the same scene: the frames with
// both lines right.
int detect_sweep_scene(const SweepScene& sc) {
    GrooveDetector det(sc.detector);
    const SceneGenerator gen(sc.spec, sc.seed);
    int right = 0;
    for (int n = 0; n < 30; ++n) {
        const SceneFrame f = gen.render(n);
        right += both_right(det.detect(f.image, n).model, f, scorer_tol(sc.spec));
    }
    return right;
}

// The plate of the parallel-scratch tests: pitch 0 and none of the generator's own
// scratches, so that the one draw_parallel_scratch() draws is the only one.
SceneSpec spec_for_a_drawn_scratch() {
    SceneSpec s = spec(0);
    s.scratches = 0;
    return s;
}

// A scratch much brighter than the scribed line, parallel to it 9 px to its right
// over rows 40..330 (60% of the height): stronger than the line itself.
void draw_parallel_scratch(SceneFrame& f) {
    const int x0 = static_cast<int>(std::lround(f.truth_x[kCalibration][40] + 9));
    const int x1 = static_cast<int>(std::lround(f.truth_x[kCalibration][330] + 9));
    cv::line(f.image, {x0, 40}, {x1, 330}, cv::Scalar(250), 3, cv::LINE_AA);
}

}  // namespace

TEST(ParticleTracker, FollowsADriftingCurvedLine) {
    SceneSpec s = spec();
    s.drift_mm_per_frame = 0.3;  // ~2 px per frame sideways
    s.curvature_per_m = 1.5;
    SceneGenerator gen(s, 21);
    TrackingEngine eng = engine_told_the_travel(s);
    EXPECT_GE(track_within_a_pixel(eng, gen, 40, 2), 38);
}

TEST(ParticleTracker, PredictionTransportsTheModelWithThePlate) {
    // A heading makes a straight path drift across the image as the plate moves: the
    // motion model must predict that drift from the travel alone.
    SceneSpec s = plain_spec(10);
    s.heading_deg = 3;
    SceneGenerator gen(s, 2);
    const SceneFrame f0 = gen.render(0), f5 = gen.render(5);
    ParticleTracker pt;
    Rng rng(1);
    pt.init(f0.truth_model, 480, rng);
    for (int i = 0; i < 5; ++i) pt.predict(s.camera, s.travel_mm_per_frame, rng);
    EXPECT_LT(mean_error(pt.mean(), f5, kCalibration), 0.2);
    EXPECT_LT(mean_error(pt.mean(), f5, kGroove), 0.2);
}

TEST(TrackingEngine, ModeSwitchLosesAndRecoversElsewhere) {
    SceneSpec s = spec();
    SceneGenerator gen(s, 5);
    SceneSpec blank = s;
    blank.lines_visible = false;
    SceneGenerator gen_blank(blank, 6);
    SceneSpec moved = s;
    moved.calibration_x_mm = s.calibration_x_mm + 6;  // the lines come back ~40 px to the right
    SceneGenerator gen_moved(moved, 7);
    TrackingConfig tc;
    TrackingEngine eng(detector_config_for(s), tc);
    std::uint64_t id = 0;
    Measurement m = eng.process(gen.render(0).image, id++);
    EXPECT_EQ(m.mode, EngineMode::kTracking);  // locked on the first clear frame
    for (int n = 1; n < 5; ++n) EXPECT_EQ(eng.process(gen.render(n).image, id++).mode, EngineMode::kTracking);
    // The lines vanish: never confident, and the track is dropped after lost_after frames.
    for (int n = 0; n < tc.lost_after + 3; ++n) {
        m = eng.process(gen_blank.render(n).image, id++);
        EXPECT_LT(std::min(m.confidence[0], m.confidence[1]), 0.5) << "blank frame " << n;
    }
    EXPECT_EQ(eng.mode(), EngineMode::kLost);
    // They come back elsewhere: re-detected and tracked there.
    const SceneFrame f = gen_moved.render(10);
    m = eng.process(f.image, id++);
    EXPECT_EQ(m.mode, EngineMode::kTracking);
    EXPECT_LT(mean_error(m.model, f, kGroove), 1.0);
    EXPECT_GE(eng.stats().redetections, 1u);
    EXPECT_GT(eng.stats().frames_lost, 0u);
}

// A scratch much brighter than the scribed line, parallel to it 9 px away over 60% of the
// height, appears at frame 5: the track must stay on the line (held, and unsure while
// the two cannot be told apart), never claiming the scratch.
TEST(TrackingEngine, DoesNotLockOntoAParallelScratch) {
    const SceneSpec s = spec_for_a_drawn_scratch();
    SceneGenerator gen(s, 8);
    TrackingConfig tc;
    TrackingEngine eng(detector_config_for(s), tc);
    for (int n = 0; n < 30; ++n) {
        SceneFrame f = gen.render(n);
        if (n >= 5) draw_parallel_scratch(f);  // from frame 5 on
        const Measurement m = eng.process(f.image, n);
        const double e = mean_error(m.model, f, kCalibration);
        const bool asserted = std::min(m.confidence[0], m.confidence[1]) >= 0.5;
        EXPECT_FALSE(asserted && e > 2.0) << "confidently on the scratch at frame " << n << " (error " << e << ")";
        if (n >= 5) {
            EXPECT_LT(e, 2.0) << "frame " << n;
        }
    }
}

TEST(TrackingEngine, DeterministicWithAFixedSeed) {
    SceneSpec s = spec();
    s.drift_mm_per_frame = 0.1;
    SceneGenerator gen(s, 12);
    TrackingEngine a(detector_config_for(s), TrackingConfig{}), b(detector_config_for(s), TrackingConfig{});
    for (int n = 0; n < 8; ++n) {
        const SceneFrame f = gen.render(n);
        const Measurement ma = a.process(f.image, n), mb = b.process(f.image, n);
        EXPECT_EQ(ma.model.a, mb.model.a);
        EXPECT_EQ(ma.confidence, mb.confidence);
    }
}

TEST(TrackingEngine, GrooveHiddenByFlameIsCarriedAndSaysHowMuchWasSeen) {
    SceneSpec s = spec(5);
    s.groove = GrooveStyle::kBevel;
    s.flame = 1.0;
    SceneGenerator gen(s, 31);
    TrackingEngine eng(detector_config_for(s), TrackingConfig{});
    // The generator's flame leaves at least half of the groove in view (about 0.5..0.9):
    // from frame 20 on, a saturated glare over the whole height hides the groove entirely.
    constexpr int kCoveredFrom = 20, kFrames = 26;
    int asserted = 0, hidden = 0;
    for (int n = 0; n < kFrames; ++n) {
        SceneFrame f = gen.render(n);
        const bool covered = n >= kCoveredFrom;
        if (covered) {
            for (int y = 0; y < f.image.rows; ++y) {
                const double xg = f.truth_x[kGroove][static_cast<size_t>(y)];
                if (!std::isfinite(xg)) continue;
                auto* row = f.image.ptr<std::uint8_t>(y);
                for (int x = 0; x < f.image.cols; ++x) {
                    const double d = (x - xg - 10.0) / 30.0;  // over the bevel and the gap beside it
                    row[x] = cv::saturate_cast<std::uint8_t>(row[x] + 400.0 * std::exp(-d * d));
                }
            }
        }
        const Measurement m = eng.process(f.image, n);
        if (std::min(m.confidence[0], m.confidence[1]) >= 0.5) {
            EXPECT_LT(mean_error(m.model, f, kGroove), 2.0) << "frame " << n;
            ++asserted;
        }
        if (covered || f.visible_fraction[kGroove] < 0.1) {
            EXPECT_LT(m.confidence[kGroove], 0.5) << "frame " << n << ": groove hidden";
            ++hidden;
        }
    }
    std::printf("asserted %d, groove hidden %d of %d frames\n", asserted, hidden, kFrames);
    EXPECT_GT(asserted, 0) << "the groove under the flame was never asserted: the first check never ran";
    EXPECT_GE(hidden, kFrames - kCoveredFrom);
}

TEST(TrackingEngine, DisagreeingReDetectionMustRepeatBeforeItReplacesAHealthyTrack) {
    // The track follows pair A; from frame 1 a second, stronger pair B (same spacing, near
    // black, 2 px wide like the scene's own lines) appears 100 px to the right, which a fresh
    // detection prefers. Re-detections run every
    // 3 frames; a confident disagreeing one must repeat 3 times before it replaces the
    // healthy track on A.
    SceneSpec s = spec();
    SceneGenerator gen(s, 5);
    TrackingConfig tc;
    tc.redetect_every = 3;
    tc.disagree_to_switch = 3;
    TrackingEngine eng(detector_config_for(s), tc);
    GrooveDetector det(detector_config_for(s));
    auto with_pair_b = [](SceneFrame f) {
        for (int line = 0; line < 2; ++line) {
            const cv::Point p0(static_cast<int>(std::lround(f.truth_x[line][0] + 100)), 0);
            const cv::Point p1(static_cast<int>(std::lround(f.truth_x[line][479] + 100)), 479);
            cv::line(f.image, p0, p1, cv::Scalar(15), 2, cv::LINE_AA);
        }
        return f;
    };
    std::uint64_t n0 = 0;
    while (n0 < 5 && eng.process(gen.render(n0).image, n0).mode != EngineMode::kTracking) ++n0;
    ASSERT_LT(n0, 5u) << "no lock on pair A";
    {
        const SceneFrame f = with_pair_b(gen.render(n0 + 1));
        const Measurement d = det.detect(f.image, n0 + 1);
        ASSERT_GT(mean_error(d.model, f, kCalibration), 50.0) << "precondition: detection alone prefers pair B";
        ASSERT_GE(std::min(d.confidence[0], d.confidence[1]), 0.5) << "precondition: and is confident";
    }
    for (std::uint64_t k = 1; k <= 9; ++k) {
        const std::uint64_t n = n0 + k;
        const SceneFrame f = with_pair_b(gen.render(n));
        const Measurement m = eng.process(f.image, n);
        if (k < 9) {
            EXPECT_EQ(eng.stats().relocks, 0u) << "frame " << n;
            EXPECT_LT(mean_error(m.model, f, kCalibration), 2.0) << "frame " << n;
        } else {
            EXPECT_EQ(eng.stats().relocks, 1u) << "third disagreeing re-detection replaces the track";
        }
    }
    EXPECT_EQ(eng.stats().redetections, 3u);
}

namespace {
// Runs detection alone and the tracking engine side by side over `frames` frames of `s` and
// checks, frame by frame, that tracking is right wherever detection alone is right (both
// lines within 2 px on average) and never confidently wrong. Returns the frames where
// detection was right.
// `scene(n)` renders frame n.
int expect_tracking_never_worse(const SceneSpec& s, const std::function<SceneFrame(int)>& scene, int frames,
                                TrackingEngine& eng) {
    GrooveDetector det(detector_config_for(s));
    int detection_right = 0;
    for (int n = 0; n < frames; ++n) {
        const SceneFrame f = scene(n);
        const Measurement d = det.detect(f.image, n);
        const Measurement m = eng.process(f.image, n);
        const bool d_ok = both_right(d.model, f, 2.0);
        const double ec = mean_error(m.model, f, kCalibration), eg = mean_error(m.model, f, kGroove);
        const bool t_ok = m.found && ec <= 2.0 && eg <= 2.0;
        detection_right += d_ok;
        EXPECT_TRUE(t_ok || !d_ok) << "frame " << n << ": detection right, tracking off by " << ec << " / " << eg
                                   << " px (mode " << static_cast<int>(m.mode) << ")";
        EXPECT_FALSE(std::min(m.confidence[0], m.confidence[1]) >= 0.5 && !t_ok)
            << "frame " << n << ": confidently wrong (" << ec << " / " << eg << " px)";
    }
    return detection_right;
}

// A moving pair followed: detection alone right on at least `min_right` frames (the
// precondition), the track never lost, and re-detected on at most `max_rescues` frames
// (followed by the motion model, not re-detected on every frame).
void expect_followed(const TrackingEngine& eng, int right, int min_right, std::uint64_t max_rescues) {
    EXPECT_GE(right, min_right) << "precondition: detection alone is right on most frames";
    EXPECT_EQ(eng.stats().frames_lost, 0u);
    EXPECT_LE(eng.stats().rescues, max_rescues);
}
}  // namespace

// The lines move ~10 px a frame sideways (the robot correcting fast): the motion model must
// follow (a velocity learned from the measurements, a search range that widens with the
// prediction error), not lose the lines until the lost-after timeout as a tracker with a
// fixed +-8 px search did.
TEST(TrackingEngine, FollowsFastLateralMotionAtLeastAsWellAsDetection) {
    SceneSpec s = spec();
    s.drift_mm_per_frame = 1.5;   // 9.8 px per frame at the image centre
    s.calibration_x_mm = -45;     // start at the left, end at the right after 36 frames
    TrackingEngine eng(detector_config_for(s), TrackingConfig{});
    SceneGenerator gen(s, 41);
    const int right = expect_tracking_never_worse(s, [&](int n) { return gen.render(n); }, 36, eng);
    expect_followed(eng, right, 30, 4);
}

// Quick lateral corrections: the lines sweep ~10 px a frame to the right for 10 frames, then
// straight back, and again (a triangle wave; the camera holds still, so only the path moves).
// At each reversal the prediction is 20 px off: that frame may need a re-detection, the
// others must be followed.
TEST(TrackingEngine, FollowsQuickLateralCorrectionsBackAndForth) {
    SceneSpec s = spec(10);
    s.drift_mm_per_frame = 1.5;
    s.travel_mm_per_frame = 0;
    s.calibration_x_mm = -30;
    TrackingConfig tc;
    tc.travel_mm_per_frame = 0;
    TrackingEngine eng(detector_config_for(s), tc);
    SceneGenerator gen(s, 42);
    const auto triangle = [](int n) { return static_cast<std::uint64_t>(n % 20 < 10 ? n % 20 : 20 - n % 20); };
    const int right = expect_tracking_never_worse(s, [&](int n) { return gen.render(triangle(n)); }, 40, eng);
    expect_followed(eng, right, 34, 5);  // rescues: the first tracked frame (no velocity yet) and the reversals
}

// 5 mm of travel a frame on a curving path: heading -20 degrees, 4 /m, so the lateral motion
// runs -5 px a frame, stops, and reverses to +11 px (+16 at the top rows) within 28 frames,
// and the lines turn by ~25 degrees in the image.
TEST(TrackingEngine, FollowsMotionThatReversesAtFiveMillimetresAFrame) {
    SceneSpec s = spec(10);
    s.travel_mm_per_frame = 5;
    s.heading_deg = -20;
    s.curvature_per_m = 4;
    s.calibration_x_mm = -5;
    TrackingEngine eng = engine_told_the_travel(s);
    SceneGenerator gen(s, 43);
    const int right = expect_tracking_never_worse(s, [&](int n) { return gen.render(n); }, 28, eng);
    expect_followed(eng, right, 24, 4);
}

// The pair jumps 40 px sideways between two frames (far outside any search range): the track's
// checks fail and the frame is re-detected at once, so the report is right on that very frame.
TEST(TrackingEngine, ReDetectsOnTheSameFrameWhenTheLinesJump) {
    SceneSpec s = spec();
    SceneGenerator gen(s, 5);
    SceneSpec moved = s;
    moved.calibration_x_mm = s.calibration_x_mm + 6;
    SceneGenerator gen_moved(moved, 5);
    TrackingEngine eng(detector_config_for(s), TrackingConfig{});
    for (int n = 0; n < 5; ++n) ASSERT_EQ(eng.process(gen.render(n).image, n).mode, EngineMode::kTracking);
    for (int n = 5; n < 8; ++n) {
        const SceneFrame f = gen_moved.render(n);
        const Measurement m = eng.process(f.image, n);
        EXPECT_EQ(m.mode, EngineMode::kTracking) << "frame " << n;
        EXPECT_LT(mean_error(m.model, f, kCalibration), 1.0) << "frame " << n;
        EXPECT_LT(mean_error(m.model, f, kGroove), 1.0) << "frame " << n;
        EXPECT_GE(std::min(m.confidence[0], m.confidence[1]), 0.5) << "frame " << n;
    }
    EXPECT_EQ(eng.stats().rescues, 1u);  // the jump frame only: afterwards the track is there
    EXPECT_EQ(eng.stats().rescued, 1u);
    EXPECT_EQ(eng.stats().frames_lost, 0u);
}

// One confidence model in every mode: a held track (a parallel scratch beside the line) or a
// reported prediction (the lines vanish) carries the detector's assessment of exactly the
// reported pair on that frame, not a capped copy of some other measurement's.
TEST(TrackingEngine, AReportedPredictionCarriesTheDetectorsAssessmentOfIt) {
    const SceneSpec s = spec_for_a_drawn_scratch();
    SceneGenerator gen(s, 8);
    SceneSpec blank = s;
    blank.lines_visible = false;
    SceneGenerator gen_blank(blank, 9);
    TrackingEngine eng(detector_config_for(s), TrackingConfig{});
    GrooveDetector judge(detector_config_for(s));
    int compared = 0;
    for (int n = 0; n < 16; ++n) {
        SceneFrame f = n < 12 ? gen.render(n) : gen_blank.render(n);
        if (n >= 5 && n < 12) draw_parallel_scratch(f);
        const std::uint64_t held = eng.stats().held;
        const Measurement m = eng.process(f.image, n);
        const bool reported_prediction = m.model.a == eng.diagnostics().prediction.a && n >= 5;
        if (eng.stats().held > held || reported_prediction) {
            const Measurement a = judge.assess(f.image, n, m.model);
            EXPECT_EQ(m.confidence, a.confidence) << "frame " << n;
            EXPECT_EQ(m.features, a.features) << "frame " << n;
            ++compared;
        }
        if (n >= 12) { EXPECT_LT(std::max(m.confidence[0], m.confidence[1]), 0.5) << "blank frame " << n; }
    }
    EXPECT_GE(compared, 5);
}

namespace {
// Advances 0.25 ms on every reading, so each stage that runs gets a positive time.
class SteppingClock : public StageClock {
public:
    seamtrack::SteadyTime now() const override { return t_ += std::chrono::microseconds(250); }

private:
    mutable seamtrack::SteadyTime t_{};
};
}  // namespace

TEST(TrackingEngine, StageTimesComeFromTheInjectedClockAndChangeNothing) {
    const SceneSpec s = spec();
    SceneGenerator gen(s, 5);
    TrackingConfig tc;
    TrackingEngine timed(detector_config_for(s), tc), plain(detector_config_for(s), tc);
    SteppingClock clock;
    bool saw_detect = false, saw_tracking = false;
    for (int n = 0; n < 6; ++n) {
        const SceneFrame f = gen.render(n);
        const Measurement a = timed.process(f.image, n, -1, &clock);
        const Measurement b = plain.process(f.image, n);
        EXPECT_EQ(a.model.a[0], b.model.a[0]) << "frame " << n;  // a clock never changes results
        EXPECT_EQ(a.confidence[1], b.confidence[1]) << "frame " << n;
        for (double t : b.stage_ms) EXPECT_EQ(t, 0.0);  // no clock, no times
        const auto ms = [&](Stage st) { return a.stage_ms[static_cast<size_t>(st)]; };
        if (n == 0) {
            saw_detect = ms(Stage::kDetect) > 0;
            EXPECT_EQ(ms(Stage::kSearch), 0.0);
        } else if (a.mode == EngineMode::kTracking) {
            saw_tracking = ms(Stage::kEdges) > 0 && ms(Stage::kFilter) > 0 && ms(Stage::kSearch) > 0;
            EXPECT_EQ(ms(Stage::kDetect), 0.0);
        }
    }
    EXPECT_TRUE(saw_detect);
    EXPECT_TRUE(saw_tracking);
}

// A wide engraved groove (1.5 mm, ~10 px here) has no edge at its centre: the tracker's
// edge-based search drifts onto one of its edges unless the centring runs while tracking
// too. Every frame must stay on the centre.
TEST(TrackingEngine, StaysOnTheCentreOfAWideEngravedGroove) {
    SceneSpec s = spec();
    s.groove = GrooveStyle::kEngraved;
    s.groove_width_mm = 1.5;
    s.calibration_width_mm = 1.2;
    s.drift_mm_per_frame = 0.2;
    SceneGenerator gen(s, 8);
    TrackingEngine eng = engine_told_the_travel(s);
    EXPECT_GE(track_within_a_pixel(eng, gen, 20, 0), 15);
}

TEST(ParticleTracker, AJumpInTheSpacingTeachesNoSpacingVelocity) {
    // The lines are parallel on the plate: the spacing in the image moves slowly. A measurement
    // whose groove jumped onto another edge (a bevel's far side) must not be extrapolated, or the
    // next prediction lands further out still; a sideways move of both lines is motion.
    const SceneSpec s = plain_spec(0);
    const LinePairModel m0 = SceneGenerator(s, 3).render(0).truth_model;
    Rng rng(1);
    ParticleTracker pt;
    pt.init(m0, 480, rng);
    pt.predict(s.camera, 0.0, rng);
    const double y0 = m0.y0, w0 = m0.x(1, y0) - m0.x(0, y0);
    LinePairModel jumped = pt.prediction();
    jumped.a[1] += 24;  // the groove onto an edge 24 px further out
    pt.observe(jumped);
    pt.predict(s.camera, 0.0, rng);
    const LinePairModel p1 = pt.prediction();
    const double w1 = p1.x(1, y0) - p1.x(0, y0);
    EXPECT_LE(w1 - (w0 + 24), 0.011 * (w0 + 24)) << "the spacing's jump was extrapolated";
    EXPECT_LT(std::abs(p1.x(0, y0) - m0.x(0, y0)), 1.0) << "half the groove's jump moved the centre on";

    LinePairModel moved = pt.prediction();
    moved.a[0] += 10;
    moved.a[1] += 10;  // both lines 10 px sideways: motion, which the velocity learns
    pt.observe(moved);
    pt.predict(s.camera, 0.0, rng);
    EXPECT_GT(pt.prediction().x(0, y0) - moved.x(0, y0), 5.0);
}

TEST(TrackingEngine, ASpacingChangeMustRepeatBeforeItIsAsserted) {
    // The track follows the pair; from frame n0 + 1 the groove is gone and a strong dark line
    // stands 20 px further out (as a bevel's far side does when its faint facing edge fades).
    // The lines are parallel on the plate, so a groove that jumps 20 px against the
    // calibration line is as likely another edge as the groove: not asserted on the first
    // frames. Repeated on 3 consecutive frames, it is believed.
    const SceneSpec s = plain_spec(0);
    SceneGenerator gen(s, 8);
    TrackingEngine eng(detector_config_for(s), TrackingConfig{});
    auto moved_groove = [](SceneFrame f) {
        for (int y = 0; y < f.image.rows; ++y) {
            const int gx = static_cast<int>(std::lround(f.truth_x[kGroove][static_cast<size_t>(y)]));
            auto* row = f.image.ptr<std::uint8_t>(y);
            for (int dx = -6; dx <= 6; ++dx) row[gx + dx] = row[gx + dx - 40];  // plate from beside it
            f.truth_x[kGroove][static_cast<size_t>(y)] += 20;
        }
        const cv::Point p0(static_cast<int>(std::lround(f.truth_x[kGroove][0])), 0);
        const cv::Point p1(static_cast<int>(std::lround(f.truth_x[kGroove][479])), 479);
        cv::line(f.image, p0, p1, cv::Scalar(15), 2, cv::LINE_AA);
        return f;
    };
    std::uint64_t n0 = 0;
    while (n0 < 5 && eng.process(gen.render(n0).image, n0).mode != EngineMode::kTracking) ++n0;
    ASSERT_LT(n0, 5u) << "no lock";
    for (std::uint64_t n = n0 + 1; n <= n0 + 2; ++n) eng.process(gen.render(n).image, n);  // a steady track
    int asserted_new = 0, first_asserted = -1;
    for (int k = 1; k <= 6; ++k) {
        const std::uint64_t n = n0 + 2 + static_cast<std::uint64_t>(k);
        const SceneFrame f = moved_groove(gen.render(n));
        const Measurement m = eng.process(f.image, n);
        const bool on_new = mean_error(m.model, f, kGroove) < 2.0;
        const bool asserted = std::min(m.confidence[0], m.confidence[1]) >= 0.5;
        if (asserted && first_asserted < 0) first_asserted = k;
        asserted_new += asserted && on_new;
        if (k <= 2) {
            EXPECT_FALSE(asserted && on_new) << "frame " << k << " after the change: asserted at once";
        }
    }
    EXPECT_GE(first_asserted, 3) << "a spacing change asserted before it repeated";
    EXPECT_GE(asserted_new, 2) << "the repeated change was never believed";
}

// A recording's replay starts from the live engine's saved state: an engine restored
// from save_state() before frame 25 gives bit-identical results from there on, in every
// mode (the state crosses a periodic re-detection at 30 and the detection of frame 25's
// track), as the engine that ran frames 0..24 itself.
TEST(TrackingEngineState, RestoredEngineContinuesBitIdentically) {
    SceneSpec s = spec(6);
    s.travel_mm_per_frame = 2.0;
    const SceneGenerator gen(s, 11);
    TrackingEngine live = engine_told_the_travel(s);
    EngineState at25;
    std::vector<Measurement> tail;
    for (int n = 0; n < 70; ++n) {
        if (n == 25) at25 = live.save_state();
        const Measurement m = live.process(gen.render(n).image, static_cast<std::uint64_t>(n + 1000));
        if (n >= 25) tail.push_back(m);
    }
    ASSERT_EQ(at25.mode, EngineMode::kTracking);
    TrackingEngine replay = engine_told_the_travel(s);
    ASSERT_TRUE(replay.restore_state(at25));
    for (int n = 25; n < 70; ++n) {
        const Measurement m = replay.process(gen.render(n).image, static_cast<std::uint64_t>(n + 1000));
        const Measurement& l = tail[static_cast<std::size_t>(n - 25)];
        ASSERT_EQ(m.mode, l.mode) << n;
        ASSERT_EQ(m.found, l.found) << n;
        ASSERT_EQ(m.offset_mm[0], l.offset_mm[0]) << n;
        ASSERT_EQ(m.offset_mm[1], l.offset_mm[1]) << n;
        ASSERT_EQ(m.confidence[0], l.confidence[0]) << n;
        ASSERT_EQ(m.confidence[1], l.confidence[1]) << n;
    }
    EXPECT_EQ(replay.stats().frames, live.stats().frames);
    EngineState bad = at25;
    bad.tracker.pop_back();
    EXPECT_FALSE(replay.restore_state(bad));
}

// The washed-out bright bevel of GrooveDetector.ABevelWashedOutOnMostRowsIsNotTakenAtItsFarEdge
// (sweep sequence 83), tracked: a track started on the bevel's far edge held it with
// confidence 1.00 on 29 of 30 frames. Nothing wrong may be asserted, and the tracker may
// not be worse than detection alone (26 of 30 frames right, as tracking is now).
TEST(TrackingEngine, ABevelWashedOutOnMostRowsIsNotTrackedAtItsFarEdge) {
    const SceneSpec s = seamtrack::test::washed_out_bright_bevel();
    SceneGenerator gen(s, seamtrack::test::kWashedOutBrightBevelSeed);
    const DetectorConfig cfg = seamtrack::test::washed_out_bright_bevel_config();
    TrackingEngine eng = engine_told_the_travel(s, cfg);
    int right = 0;
    for (int n = 0; n < 30; ++n) {
        const SceneFrame f = gen.render(n);
        const Measurement m = eng.process(f.image, n);
        const bool ok = both_right(m.model, f, 2.0);
        const bool sure = pair_asserted(m);
        EXPECT_TRUE(ok || !sure) << "frame " << n << ": asserted a wrong pair";
        right += ok;
    }
    std::printf("both lines right on %d of 30 frames\n", right);
    EXPECT_GE(right, 22);
}

// A bright bevel 3.6 mm wide only 6-8 grey above the plate, on a path curving at 4.3 /m,
// pitch 17 degrees, under a flame (sweep sequence 206): from frame 22 the track is
// poor and the re-detections land on the bevel's far edge, 25 px out, unsure. When the
// most likely of the unsure candidates could be such a detection at another spacing, the
// track coasted there and stayed on the far edge (here frames 24-28, 26 px off; in the
// sweep its narrowed search also asserted it at 1.00 on two frames, then slid 42 px onto
// the kerf's far side). An unsure detection that changes the spacing now moves neither
// the output nor the track, just as a sure one must repeat first.
// The bound is 12 px, half way to the far edge: since the groove's ambiguity is taken
// on the facing edge the detector moved it to (2026-12-24), frame 0 is asserted and the
// track starts a frame earlier; from frame 17 it is held, unasserted, on its motion model
// and drifts to 8.7 px (5 px or less before). Whatever is asserted stays within 3 px.
TEST(TrackingEngine, AnUnsureDetectionAtAnotherSpacingDoesNotMoveTheTrack) {
    // Sweep sequence 206 (seed 1): its `synth` options from `seamtrack sweep --per-sequence`.
    const SweepScene sc = sweep_scene(
        "--seed 8853123928752299769 --width 640 --height 480 --focal 1742.965388 --cx 319.5 "
        "--cy 239.5 --camera-height 274.9808515 --pitch 17.37035453 --spacing 29.25751474 "
        "--prior-spacing 30.18013917 --calibration-x -14.62839387 --heading -0.4870593545 "
        "--curvature 4.290658587 --drift -0.1215562977 --travel 3.208306417 --groove bevel "
        "--calibration-dark --wear 0.1966633685 --rust 0.212086935 --scratches 0.6908569858 "
        "--scratches-parallel 0.35 --glare 0.309535212 --flame 0.847480113 --noise 2.553955163 "
        "--texture 0.7584197334 --nicks 0.3481975548 --blur 1.082451725 --plate-level 123.9956311 "
        "--calibration-width 0.7629854954 --calibration-contrast 57.63392638 "
        "--groove-width 0.3779580633 --groove-contrast 45.44080737 --bevel-width 3.602296949 "
        "--kerf 2.684921727 --bevel-contrast 26.20735125 --bevel-sign 1 --exposure 0.4942215054 "
        "--vignetting 0 --grinding 0 --motion-blur 1.448984627 --lateral-osc 0.3938681838 "
        "--lateral-osc-period 19.09352567 --lateral-osc-phase 258.2202219");
    const SceneSpec& s = sc.spec;
    SceneGenerator gen(s, sc.seed);
    DetectorConfig cfg = sc.detector;  // the prior spacing: 30.18013917 mm
    TrackingEngine eng = engine_told_the_travel(s, cfg);
    int far = 0;
    for (int n = 0; n < 29; ++n) {  // on frame 29 the groove leaves the image
        const SceneFrame f = gen.render(n);
        const Measurement m = eng.process(f.image, n);
        const double eg = mean_error(m.model, f, kGroove);
        EXPECT_LT(eg, 12.0) << "frame " << n << ": the groove is " << eg << " px off";
        if (std::min(m.confidence[kCalibration], m.confidence[kGroove]) >= 0.5) {
            EXPECT_LT(std::max(eg, mean_error(m.model, f, kCalibration)), 3.0) << "frame " << n << ": asserted off";
        }
        far += eg >= 12.0;
    }
    std::printf("groove 12 px or more off on %d of 29 frames; %llu same-frame re-detections\n", far,
                static_cast<unsigned long long>(eng.stats().rescues));
    EXPECT_GT(eng.stats().rescues, 0u) << "the track never failed its checks: the case did not occur";
}

// Scribed lines 0.2 mm wide under 3.3 px of motion blur, rust and scratches, on a curved
// path, pitch 17.7 degrees (sweep sequence 187): detection alone is right on 7 of 30 frames
// (3 of them unsure). A detection that is well seen but unsure on two frames in a
// row, in the same place, starts the track (docs/algorithm.md section 9), which then follows
// the pair on every frame; without that rule the engine kept detecting and was right on 21.
// (Until the offset search weighed the profile's prominence, this test used sequence 241's
// scene, where detection alone now takes the grinding streak on only 2 frames, and the
// one-sure rule starts the track there as well.) Since the waiting pair is searched again on
// the next frame (TrackingEngine::acquire), that search alone also starts the track here,
// and the rule no longer changes a frame of the full sweep: the test fails (21 right) only
// without both.
TEST(TrackingEngine, AWellSeenUnsurePairThatRepeatsStartsTheTrack) {
    // Sweep sequence 187 (seed 1): its `synth` options from `seamtrack sweep --per-sequence`.
    const SweepScene sc = sweep_scene(
        "--seed 5998196370049414277 --width 640 --height 480 --focal 1498.962625 --cx 319.5 "
        "--cy 239.5 --camera-height 250.2224573 --pitch 17.73186255 --spacing 29.80675519 "
        "--prior-spacing 29.61050898 --calibration-x -14.90196442 --heading -1.201462035 "
        "--curvature -2.295165342 --drift 0.1425919025 --travel 2.935842843 --groove engraved "
        "--wear 0.270699886 --rust 0.5173017597 --scratches 0.6735464027 --scratches-parallel 0.35 "
        "--glare 0.2526296119 --flame 0 --noise 3.949163281 --texture 0.7082456131 "
        "--nicks 0.1727933808 --blur 0.9194557831 --plate-level 111.7780654 "
        "--calibration-width 0.2222611915 --calibration-contrast 30.91438159 "
        "--groove-width 0.2029955016 --groove-contrast 50.87272196 --bevel-width 5.904291748 "
        "--kerf 3.001400125 --bevel-contrast 45.25873107 --bevel-sign -1 --exposure 1.123730844 "
        "--vignetting 0 --grinding 0 --motion-blur 3.347556545 --lateral-osc 0 "
        "--lateral-osc-period 20 --lateral-osc-phase 0");
    const SceneSpec& s = sc.spec;
    SceneGenerator gen(s, sc.seed);
    DetectorConfig cfg = sc.detector;  // the prior spacing: 29.61050898 mm
    TrackingEngine eng = engine_told_the_travel(s, cfg);
    GrooveDetector det(cfg);
    int det_right = 0, det_unsure_right = 0, trk_right = 0, tracking_by_frame_2 = 0;
    EngineState at1;
    Measurement live1;
    for (int n = 0; n < 30; ++n) {
        const SceneFrame f = gen.render(n);
        const Measurement d = det.detect(f.image, n);
        if (n == 1) at1 = eng.save_state();
        const Measurement m = eng.process(f.image, n);
        if (n == 1) live1 = m;
        const bool d_ok = both_right(d.model, f, 2.0);
        const bool ok = both_right(m.model, f, 2.0);
        const bool sure = pair_asserted(m);
        EXPECT_TRUE(ok || !sure) << "frame " << n << ": asserted a wrong pair";
        det_right += d_ok;
        det_unsure_right += d_ok && std::min(d.confidence[kCalibration], d.confidence[kGroove]) < 0.5;
        trk_right += ok;
        if (n == 2) tracking_by_frame_2 = m.mode == EngineMode::kTracking;
    }
    std::printf("detection alone right on %d of 30 frames (%d of them unsure), tracking on %d\n", det_right,
                det_unsure_right, trk_right);
    ASSERT_LE(det_right, 10) << "precondition: detection alone is wrong on most frames";
    ASSERT_GE(det_unsure_right, 2) << "precondition: detection alone is right but unsure on some frames";
    EXPECT_TRUE(tracking_by_frame_2);
    EXPECT_GE(trk_right, 28);
    // The unsure pair waiting for its repeat is engine state: a recording that starts on
    // frame 1 replays the lock as the live engine made it.
    ASSERT_TRUE(at1.pending_valid);
    TrackingEngine replay = engine_told_the_travel(s, cfg);
    ASSERT_TRUE(replay.restore_state(at1));
    const Measurement r1 = replay.process(gen.render(1).image, 1);
    EXPECT_EQ(r1.mode, live1.mode);
    EXPECT_EQ(r1.offset_mm[0], live1.offset_mm[0]);
    EXPECT_EQ(r1.offset_mm[1], live1.offset_mm[1]);
}

// A glare that washes out a line on 62% of its rows, with flame, parallel scratches and
// high gain noise, pitch 16 degrees, 1280x1024 (sweep sequence 105): detection alone is
// right on 21 of 30 frames, on 20 of them with only one line sure, and jumps onto another
// pair on the others. A pair that repeats in place on three frames with one line sure starts
// the track, which carries the unsure line with the sure one: 25 frames right; without that
// rule, 21. (Until the offset search weighed the profile's prominence, this test used
// sequence 181's scene, where the rule now gains 2 frames.) Since the waiting pair is
// searched again on the next frame: 27 right, and 29 without the rule, whose track starts
// only after frame 3; the rule still gains frames elsewhere (on the full sweep, without it,
// sequences 140, 4, 181, 295, 66 and 138 lose 14 frames, 37, 105, 227 and 156 gain 16), and this test
// fails without it on the start by frame 3.
TEST(TrackingEngine, AOneLineSurePairThatRepeatsThreeTimesStartsTheTrack) {
    // Sweep sequence 105 (seed 1): its `synth` options from `seamtrack sweep --per-sequence`.
    const SweepScene sc = sweep_scene(
        "--seed 2610728370644594649 --width 1280 --height 1024 --focal 3876.219498 --cx 639.5 "
        "--cy 511.5 --camera-height 247.5568342 --pitch 16.4150771 --spacing 42.49906074 "
        "--prior-spacing 40.58088565 --calibration-x -21.24986261 --heading 6.523157294 --curvature 0 "
        "--drift -0.1387739974 --travel 1.674872311 --groove engraved --calibration-dark "
        "--wear 0.1167169336 --rust 0.7198296063 --scratches 0.8857924824 "
        "--scratches-parallel 0.8571573337 --glare 0.8410221453 --flame 0.8400639841 "
        "--noise 6.699600665 --texture 0.7621414899 --nicks 0.0512156373 --blur 0.9583221654 "
        "--plate-level 146.1809056 --calibration-width 0.392122951 --calibration-contrast 43.37923975 "
        "--groove-width 0.4905767062 --groove-contrast 45.6814334 --bevel-width 5.755425858 "
        "--kerf 1.877924758 --bevel-contrast 35.38439221 --bevel-sign -1 --exposure 1.111083712 "
        "--vignetting 0 --grinding 0 --motion-blur 0 --lateral-osc 0 --lateral-osc-period 20 "
        "--lateral-osc-phase 0");
    const SceneSpec& s = sc.spec;
    SceneGenerator gen(s, sc.seed);
    DetectorConfig cfg = sc.detector;  // the prior spacing: 40.58088565 mm
    TrackingEngine eng = engine_told_the_travel(s, cfg);
    GrooveDetector det(cfg);
    const double tol = scorer_tol(s);
    int det_right = 0, one_sure = 0, trk_right = 0, tracking_by_frame_3 = 0;
    for (int n = 0; n < 30; ++n) {
        const SceneFrame f = gen.render(n);
        const Measurement d = det.detect(f.image, n);
        const Measurement m = eng.process(f.image, n);
        const bool d_ok = both_right(d.model, f, tol);
        const bool ok = both_right(m.model, f, tol);
        const bool sure = pair_asserted(m);
        EXPECT_TRUE(ok || !sure) << "frame " << n << ": asserted a wrong pair";
        det_right += d_ok;
        one_sure += d_ok && std::max(d.confidence[kCalibration], d.confidence[kGroove]) >= 0.5 &&
                    std::min(d.confidence[kCalibration], d.confidence[kGroove]) < 0.5;
        trk_right += ok;
        if (n == 3) tracking_by_frame_3 = m.mode == EngineMode::kTracking;
    }
    std::printf("detection alone right on %d of 30 frames (%d with one line sure), tracking on %d\n", det_right,
                one_sure, trk_right);
    ASSERT_LE(det_right, 22) << "precondition: detection alone jumps on some frames";
    ASSERT_GE(one_sure, 10) << "precondition: detection alone is right with one line sure";
    EXPECT_TRUE(tracking_by_frame_3);
    EXPECT_GE(trk_right, det_right + 4);
}

// The pair waiting for its repeat is searched for again, near where it was, on a frame where
// the frame-wide detection finds another pair, and the one the detector ranks higher (by a
// margin) is kept. Sweep sequence 140's scene (a 5.6 mm bevel under a glare over most of the
// frame, flame, rust, grinding and parallel scratches, 4.6 mm travel per frame): detection
// alone is right on 23 of 30 frames (20 before the ridge centring looked past clipped rows,
// 15 before the clipped rows were left out of the templates) and finds other pairs in
// between, so the pair seldom repeats on consecutive frames: without the search the track
// starts late (19 frames tracking, 24 right; 17 and 22 before the templates). With the
// pair searched for again: 28 frames tracking, 30 right.
TEST(TrackingEngine, APairWaitingForItsRepeatIsSearchedForAgainWhereAnotherPairWinsTheFrame) {
    // Sweep sequence 140 (seed 1): its `synth` options from `seamtrack sweep --per-sequence`.
    const SweepScene sc = sweep_scene(
        "--seed 18036326512377197536 --width 768 --height 576 --focal 2137.457979 --cx 383.5 "
        "--cy 287.5 --camera-height 254.3918111 --pitch 8.199641214 --spacing 30.7287664 "
        "--prior-spacing 30.55353728 --calibration-x -21.02922446 --heading 0 --curvature 0 "
        "--drift -0.03743906753 --travel 4.643850335 --groove bevel --wear 0.3302345852 "
        "--rust 0.7601472351 --scratches 0.5373711394 --scratches-parallel 0.853337589 "
        "--glare 0.9364030754 --flame 0.6899774662 --noise 5.071663748 --texture 0.5987248496 "
        "--nicks 0.5364687479 --blur 0.651900658 --plate-level 122.0122292 "
        "--calibration-width 1.299457435 --calibration-contrast 45.37420639 "
        "--groove-width 1.405560978 --groove-contrast 58.98888711 --bevel-width 5.582822565 "
        "--kerf 0.5310429151 --bevel-contrast 48.50534254 --bevel-sign -1 --exposure 1.149082534 "
        "--vignetting 0.4086476679 --grinding 0.5870338922 --motion-blur 0.7680269114 --lateral-osc 0 "
        "--lateral-osc-period 20 --lateral-osc-phase 0");
    const SceneSpec& s = sc.spec;
    const double tol = scorer_tol(s);
    struct Run {
        int det_right = 0, trk_right = 0, tracking = 0;
    };
    auto run = [&](const DetectorConfig& cfg) {  // the prior spacing: 30.55353728 mm
        SceneGenerator gen(s, sc.seed);
        TrackingEngine eng = engine_told_the_travel(s, cfg);
        GrooveDetector det(cfg);
        Run r;
        for (int n = 0; n < 30; ++n) {
            const SceneFrame f = gen.render(n);
            const Measurement d = det.detect(f.image, n);
            const Measurement m = eng.process(f.image, n);
            const bool ok = both_right(m.model, f, tol);
            EXPECT_TRUE(ok || !pair_asserted(m)) << "frame " << n << ": asserted a wrong pair";
            r.det_right += both_right(d.model, f, tol);
            r.trk_right += ok;
            r.tracking += m.mode == EngineMode::kTracking;
        }
        return r;
    };
    // On the detector this was written against (since the unmoved-groove check detection
    // alone loses the pair on fewer frames here), and as configured.
    const Run old = run(without_unmoved_groove_check(sc).detector);
    const Run now = run(sc.detector);
    std::printf(
        "detection alone right on %d of 30 frames, tracking on %d (%d frames tracking); as configured: %d, %d (%d)\n",
        old.det_right, old.trk_right, old.tracking, now.det_right, now.trk_right, now.tracking);
    ASSERT_LE(old.det_right, 23) << "precondition: detection alone loses the pair on many frames";
    EXPECT_GE(old.tracking, 24);
    EXPECT_GE(old.trk_right, old.det_right + 6);
    EXPECT_GE(now.tracking, 24);
    EXPECT_GE(now.trk_right, std::max(old.trk_right, now.det_right));
}

// A pair that repeats while it moves fast across the image is the same pair: both lines
// shift by the same few pixels and the spacing stays (TrackingEngine::repeats). Sweep
// sequence 4's scene from its frame 14 on (a dark calibration line 0.2-0.3 in confidence,
// the bevel groove sure, the pair moving about 5.4 px per frame at 640 px): the repeat rule
// asked both offsets to agree within agree_px (3 px) and the track never started again.
TEST(TrackingEngine, APairThatRepeatsWhileMovingFastStartsTheTrack) {
    // Sweep sequence 4 (seed 1): its `synth` options from `seamtrack sweep --per-sequence`.
    const SweepScene sc = sweep_scene(
        "--seed 3973942587285126539 --width 640 --height 480 --focal 1616.08519 --cx 319.5 --cy 239.5 "
        "--camera-height 249.5327696 --pitch 16.66176251 --spacing 39.64638266 "
        "--prior-spacing 40.6975837 --calibration-x -17.59575824 --heading -5.431465729 "
        "--curvature 1.529309184 --drift 0.03268686427 --travel 4.287802478 --groove bevel "
        "--calibration-dark --wear 0.07341396321 --rust 0.801955794 --scratches 0.5282349265 "
        "--scratches-parallel 0.35 --glare 0.9190781386 --flame 0 --noise 7.295398987 "
        "--texture 0.9399970094 --nicks 0.07439657698 --blur 0.5430260799 --plate-level 95.33423033 "
        "--calibration-width 0.2235380223 --calibration-contrast 13.47220065 "
        "--groove-width 1.098600359 --groove-contrast 82.71864297 --bevel-width 3.727463721 "
        "--kerf 2.725761174 --bevel-contrast 37.50262021 --bevel-sign 1 --exposure 1.711396069 "
        "--vignetting 0 --grinding 0 --motion-blur 0 --lateral-osc 0 --lateral-osc-period 20 "
        "--lateral-osc-phase 0");
    const SceneSpec& s = sc.spec;
    SceneGenerator gen(s, sc.seed);
    DetectorConfig cfg = sc.detector;  // the prior spacing: 40.6975837 mm
    TrackingEngine eng = engine_told_the_travel(s, cfg);
    GrooveDetector det(cfg);
    const double tol = scorer_tol(s);
    int det_right = 0, trk_right = 0, tracking = 0, moved = 0;
    double prev_x = std::nan("");
    for (int n = 14; n < 30; ++n) {
        const SceneFrame f = gen.render(n);
        const Measurement d = det.detect(f.image, n);
        const Measurement m = eng.process(f.image, n);
        const bool d_ok = both_right(d.model, f, tol);
        const bool ok = both_right(m.model, f, tol);
        const bool sure = pair_asserted(m);
        EXPECT_TRUE(ok || !sure) << "frame " << n << ": asserted a wrong pair";
        det_right += d_ok;
        trk_right += ok;
        tracking += m.mode == EngineMode::kTracking;
        const double x = f.truth_x[kGroove][static_cast<std::size_t>(s.camera.height / 2)];
        moved += std::abs(x - prev_x) > 4.0;  // false on the first frame (NaN)
        prev_x = x;
    }
    std::printf("detection alone right on %d of 16 frames, tracking on %d (%d frames tracking, %d moved > 4 px)\n",
                det_right, trk_right, tracking, moved);
    ASSERT_GE(moved, 8) << "precondition: the pair moves more than agree_px between frames";
    ASSERT_LE(det_right, 13) << "precondition: detection alone misses some frames";
    EXPECT_GE(tracking, 10);
    EXPECT_GE(trk_right, det_right + 2);
}

// An unsure detection far from a track that was seen or held on the frame before is another
// structure, not the lines: it is no candidate for the frame (TrackingEngine::most_likely).
// Sweep sequence 227's scene (an over-exposed plate, a flame, a glare, a 0.2 mm groove): the
// track is right up to frame 4, there with the calibration line at the withheld cap and the
// groove sure (kept, not a poor frame: keep_conf); on frame 5 the narrowed search and the
// prediction are both unsure (the flame), and the frame-wide detection finds the pair
// shifted by one line, about 236 px away, with its calibration line at 0.83. Without the
// rule the track followed that detection and stayed on it on frames 6 and 7.
// (Until 2026-12-24, seventh session, this test used sequence 295, frames 23-25: since
// the gate's length factor its groove, leaving the image, is withheld from frame 21, and
// there the rule no longer decides anything.)
TEST(TrackingEngine, AnUnsureDetectionFarFromAHealthyTrackDoesNotTakeIt) {
    // Sweep sequence 227 (seed 1): its `synth` options from `seamtrack sweep --per-sequence`.
    const SweepScene sc = sweep_scene(
        "--seed 1384441750564418292 --width 768 --height 576 --focal 1911.499705 --cx 383.5 "
        "--cy 287.5 --camera-height 239.6030456 --pitch 0.9257523726 --spacing 29.62436579 "
        "--prior-spacing 30.67126377 --calibration-x -16.52176852 --heading 0 --curvature 0 "
        "--drift -0.04695529472 --travel 2.447479883 --groove engraved --wear 0.158128872 "
        "--rust 0.4681615072 --scratches 0.9981887781 --scratches-parallel 0.35 "
        "--glare 0.7659092002 --flame 0.5696166331 --noise 2.916608384 --texture 0.8840556545 "
        "--nicks 0.5591335951 --blur 0.6411182412 --plate-level 148.3956346 "
        "--calibration-width 0.4884163257 --calibration-contrast 29.86947117 "
        "--groove-width 0.2046592834 --groove-contrast 53.34855249 --bevel-width 3.161887472 "
        "--kerf 1.235186957 --bevel-contrast 42.2689414 --bevel-sign 1 --exposure 1.277260121 "
        "--vignetting 0.5923618952 --grinding 0 --motion-blur 0 --lateral-osc 2.646785002 "
        "--lateral-osc-period 21.16303602 --lateral-osc-phase 49.05016442");
    const SceneSpec& s = sc.spec;
    SceneGenerator gen(s, sc.seed);
    DetectorConfig cfg = sc.detector;  // the prior spacing: 30.67126377 mm
    TrackingEngine eng = engine_told_the_travel(s, cfg);
    GrooveDetector det(cfg);
    const double tol = scorer_tol(s);
    const double keep = TrackingConfig{}.keep_conf;
    for (int n = 0; n < 30; ++n) {
        const SceneFrame f = gen.render(n);
        const Measurement m = eng.process(f.image, n);
        const bool ok = both_right(m.model, f, tol);
        const bool sure = pair_asserted(m);
        EXPECT_TRUE(ok || !sure) << "frame " << n << ": asserted a wrong pair";
        if (n == 4) {
            ASSERT_TRUE(ok && m.mode == EngineMode::kTracking &&
                        std::min(m.confidence[kCalibration], m.confidence[kGroove]) >= keep)
                << "precondition: a track right and kept on frame 4";
        } else if (n == 5) {
            const Measurement d = det.detect(f.image, n);
            ASSERT_GT(mean_error(d.model, f, kCalibration), 100.0)
                << "precondition: detection alone is far off on frame 5";
            ASSERT_LT(std::min(d.confidence[kCalibration], d.confidence[kGroove]), 0.5) << "precondition: and unsure";
        }
        if (n >= 6) {
            EXPECT_TRUE(ok) << "frame " << n << ": the track left the lines";
        }
    }
}

// Two scribed lines about 0.3 mm wide on a 1280 x 1024 plate with strong grinding streaks,
// vignetting 0.94 and quick lateral corrections of 6.7 mm over 10 frames (sweep sequence
// 280). On frame 3 the young track's narrowed search lands 27 px off, on the streaks, and
// neither it (0.46 / 0.33) nor the same-frame detection, right with both lines at the
// withheld cap (0.49 / 0.49), is sure; the gate's evidence scores are a near tie and the
// track kept its own. The detection now also wins when its lower confidence is higher by
// prefer_conf_margin (TrackingEngine::most_likely). With the rule switched off
// (prefer_conf_margin 2) the engine is wrong on that frame: the test runs both.
TEST(TrackingEngine, ASurerDetectionReplacesATrackThatSlidOntoTheStreaks) {
    // Sweep sequence 280 (seed 1): its `synth` options from `seamtrack sweep --per-sequence`.
    const SweepScene sc = sweep_scene(
        "--seed 16794229764372917841 --width 1280 --height 1024 --focal 3204.37663 --cx 639.5 "
        "--cy 511.5 --camera-height 285.750395 --pitch 1.943743531 --spacing 32.30770485 "
        "--prior-spacing 32.66076321 --calibration-x -18.54637804 --heading 0 --curvature 0 "
        "--drift 0.04014497397 --travel 3.47741189 --groove engraved --wear 0.3125710713 "
        "--rust 0.2944876872 --scratches 0.9101391386 --scratches-parallel 0.35 --glare 0.2793477048 "
        "--flame 0 --noise 4.424252588 --texture 0.9549272501 --nicks 0.002852812512 "
        "--blur 0.6664476135 --plate-level 94.11830559 --calibration-width 0.3097680499 "
        "--calibration-contrast 44.24968018 --groove-width 0.3158634651 --groove-contrast 48.61648892 "
        "--bevel-width 3.442077533 --kerf 3.82679687 --bevel-contrast 53.5762975 --bevel-sign 1 "
        "--exposure 1.596690342 --vignetting 0.9358252406 --grinding 0.8624193819 --motion-blur 0 "
        "--lateral-osc 6.684002103 --lateral-osc-period 10.20717592 --lateral-osc-phase 233.5741794");
    TrackingConfig without_rule;
    without_rule.prefer_conf_margin = 2.0;
    const SweepTracking with_rule = track_sweep_scene(sc, TrackingConfig{});
    const SweepTracking without = track_sweep_scene(sc, without_rule);
    std::printf("right on %d of 30 frames (%d without the rule)\n", with_rule.right, without.right);
    EXPECT_EQ(with_rule.right, 30);
    EXPECT_LT(without.right, with_rule.right) << "the case did not occur: the rule decides nothing here";
    EXPECT_EQ(with_rule.wrong_asserted, 0);
}

// A faint calibration line (contrast 19 under noise 6.4, seen on about a fifth of its rows
// beside a glare, the rest clipped) and a clear engraved groove, the spacing 11% over its
// prior (sweep sequence 272). The track holds the pair with the calibration line at the
// withheld cap (0.49) and the groove sure: no frame is "seen" (both >= 0.5), and after
// lost_after such frames the track was dropped; detection alone then placed the calibration
// line 13-45 px off on most frames, and the track restarted on one of those. A frame whose
// report is the track's own with both lines at keep_conf (0.45) or more is no longer a poor
// frame (TrackingEngine::update_track). With the rule switched off (keep_conf 2) the track
// is dropped: the test runs both.
TEST(TrackingEngine, ATrackProbablyRightThoughUnsureIsNotDropped) {
    // Sweep sequence 272 (seed 1): its `synth` options from `seamtrack sweep --per-sequence`.
    const SweepScene sc = sweep_scene(
        "--seed 12483170459401667060 --width 768 --height 576 --focal 1968.462584 --cx 383.5 "
        "--cy 287.5 --camera-height 237.5265957 --pitch 18.8038046 --spacing 38.96653771 "
        "--prior-spacing 35.07921038 --calibration-x -14.82221106 --heading 0 --curvature 0 "
        "--drift 0.01468116212 --travel 3.002057351 --groove engraved --wear 0.2525399708 "
        "--rust 0.677653907 --scratches 0.930241705 --scratches-parallel 0.7095885114 "
        "--glare 0.8509808652 --flame 0 --noise 6.409559467 --texture 0.5631202867 "
        "--nicks 0.4824802194 --blur 0.5893799423 --plate-level 120.0158134 "
        "--calibration-width 0.8505644514 --calibration-contrast 18.87307552 "
        "--groove-width 0.4093224647 --groove-contrast 53.22647767 --bevel-width 5.783865781 "
        "--kerf 3.822641631 --bevel-contrast 30.20600631 --bevel-sign -1 --exposure 1.8 "
        "--vignetting 0.7914891047 --grinding 0.4482298987 --motion-blur 0 --lateral-osc 0 "
        "--lateral-osc-period 20 --lateral-osc-phase 0");
    TrackingConfig without_rule;
    without_rule.keep_conf = 2.0;
    // The rule on the detector it was written against (since the unmoved-groove check,
    // detection alone places the calibration line better after each drop), and as configured.
    const SweepScene old = without_unmoved_groove_check(sc);
    const SweepTracking with_rule = track_sweep_scene(old, TrackingConfig{});
    const SweepTracking without = track_sweep_scene(old, without_rule);
    const SweepTracking as_configured = track_sweep_scene(sc, TrackingConfig{});
    std::printf("right on %d of 30 frames, %d lost (without the rule: %d right, %d lost; as configured: %d, %d)\n",
                with_rule.right, with_rule.lost, without.right, without.lost, as_configured.right, as_configured.lost);
    EXPECT_GE(as_configured.right, with_rule.right);
    EXPECT_EQ(as_configured.lost, 0);
    EXPECT_EQ(as_configured.wrong_asserted, 0);
    EXPECT_GE(with_rule.right, 26);
    EXPECT_EQ(with_rule.lost, 0);
    // (Without the rule, 12 right before the ridge centring looked past clipped rows: since
    // then detection alone places the calibration line better after each drop.)
    EXPECT_GE(without.lost, 6) << "the case did not occur: the track is not dropped without the rule";
    EXPECT_LE(without.right, with_rule.right - 5) << "the case did not occur: the rule decides nothing here";
    EXPECT_EQ(with_rule.wrong_asserted, 0);
}

// A bright over-exposed plate (gain 1.8, a glare over most of it, vignetting) whose
// calibration line and engraved groove each have a coherent rival one spacing over: two
// pairs, each with one line sure and the other at the withheld cap (sweep sequence 53 of
// seed 2, a seed the engine was not tuned on). Detection alone takes the right pair on 20
// of 30 frames; the track started on the other, and as it still found its pair on every
// frame, the right pair was refused as a detection at another spacing beyond the search
// range, frame after frame. A refused detection no less likely than the track that repeats
// at the same offsets from it on rival_to_switch (3) frames in a row now relocks the
// track (TrackingEngine::most_likely): 18 frames right, one relock, when it was written
// (20 now, with the track's unseen groove no longer ranking the rival out); with the rule
// switched off (0) the track held the other pair longer, 14 right (0 now: it holds it to the
// end). The test runs both. Since the
// detector breaks near ties of unsure pairs by how well their weaker line is seen
// (DetectorConfig::withheld_tie, GrooveDetector.OfTwoUnsurePairsTheOneWhoseWeakerLineIsSeenWins)
// detection takes the right pair from the first frame and the track never holds the other:
// 30 right, no relock. This test turns that tie-break off, so that the track starts on the
// shifted pair as it did, to keep the rule checked on the case it was written for.
TEST(TrackingEngine, ARefusedDetectionThatKeepsRepeatingRelocksTheTrack) {
    SweepScene sc = sweep_scene(seamtrack::test::kSeed2Sequence53);  // tests/support/sweep_scenes.hpp
    sc.detector.withheld_tie = 0;  // the detection of before the tie-break (above)
    TrackingConfig without_rule;
    without_rule.rival_to_switch = 0;
    const SweepTracking with_rule = track_sweep_scene(sc, TrackingConfig{});
    const SweepTracking without = track_sweep_scene(sc, without_rule);
    std::printf("right on %d of 30 frames, %d relocks (without the rule: %d right, %d relocks)\n", with_rule.right,
                with_rule.relocks, without.right, without.relocks);
    EXPECT_GE(with_rule.right, 17);
    EXPECT_GE(with_rule.relocks, 1);
    EXPECT_LE(without.right, with_rule.right - 3) << "the case did not occur: the rule decides nothing here";
    EXPECT_EQ(with_rule.wrong_asserted, 0);
}

// A rival that is the track's own groove seen from its far side (sweep sequence 23 of seed 3:
// a bevel washed out white, its far edge at a kerf 48 px right of the facing edge, the
// groove's truth; GrooveDetector.ABevelsFarEdgeBesideABarelySeenFacingEdgeIsNotAsserted). The
// track holds the facing edge, unsure on every other frame. Detection, no longer sure of the far
// edge, reports it with the facing edge as its alternative (Measurement::groove_alternative_px);
// taken for another pair with its calibration line sure, it relocked the track onto the far
// edge on frame 25, which the track then asserted at 0.98-0.99 to the end. A detection whose
// groove's alternative is where the track's groove is is no rival
// (TrackingConfig::alternative_is_own): none asserted wrong. The test runs both.
TEST(TrackingEngine, ARivalWhoseGroovesAlternativeIsTheTracksGrooveDoesNotRelockIt) {
    const SweepScene sc = sweep_scene(seamtrack::test::kSeed3Sequence23);  // tests/support/sweep_scenes.hpp
    TrackingConfig without_rule;
    without_rule.alternative_is_own = false;
    const SweepTracking with_rule = track_sweep_scene(sc, TrackingConfig{});
    const SweepTracking without = track_sweep_scene(sc, without_rule);
    std::printf(
        "right on %d of 30 frames, %d asserted wrong, %d relocks (without the rule: %d right, %d asserted "
        "wrong, %d relocks)\n",
        with_rule.right, with_rule.wrong_asserted, with_rule.relocks, without.right, without.wrong_asserted,
        without.relocks);
    EXPECT_EQ(with_rule.wrong_asserted, 0);
    EXPECT_GE(with_rule.right, 24);
    EXPECT_GE(without.wrong_asserted, 3) << "the case did not occur: the rule decides nothing here";
    EXPECT_GE(without.relocks, with_rule.relocks + 1);
}

// A pair shifted by one line that started the track on the narrowed search's own confidence
// (sweep sequence 289 of seed 3, a seed the engine was not tuned on). On frames 0-1 detection
// takes the engraved groove for the calibration line (sure) and puts the groove one spacing
// further on plain plate (coverage 0); on frame 2 it finds the right pair, the groove sure and
// the calibration line, clipped white on most rows, at 0.11. The waiting shifted pair,
// searched again near where it was, held 0.35 there only because a narrowed search's
// `tracked` feature lifts a withheld line's probability: it won, started the track, and held it
// (right on 3 of 30 frames, detection alone on 7). Its groove has no pixel of its own, so it is
// now ranked as a frame-wide detection would rank it (TrackingConfig::rank_pending_frame_wide):
// it loses, and the track starts on the right pair (18 of 30). The test runs both, and
// detection alone.
TEST(TrackingEngine, APendingPairIsRankedAsAFrameWideDetectionWouldRankIt) {
    const SweepScene sc = sweep_scene(seamtrack::test::kSeed3Sequence289);  // tests/support/sweep_scenes.hpp
    const int det_right = detect_sweep_scene(sc);
    TrackingConfig without_rule;
    without_rule.rank_pending_frame_wide = false;
    const SweepTracking with_rule = track_sweep_scene(sc, TrackingConfig{});
    const SweepTracking without = track_sweep_scene(sc, without_rule);
    std::printf("right on %d of 30 frames, %d asserted wrong (detection alone %d; without the rule: %d right)\n",
                with_rule.right, with_rule.wrong_asserted, det_right, without.right);
    EXPECT_LT(without.right, det_right) << "the case did not occur: tracking was not below detection without the rule";
    EXPECT_GE(with_rule.right, det_right + 8);
    EXPECT_EQ(with_rule.wrong_asserted, 0);
}

// A pair shifted by one line (sweep sequence 266 of seed 2, a seed the engine was not tuned
// on: 768x576, pitch 19 degrees, glare 0.94 over a bright plate). On its first frames
// detection takes the engraved groove for the calibration line and puts the groove one
// spacing further, beyond the image's right edge on most rows, where nothing of it is seen
// (coverage 0); the track starts there. From frame 3 detection finds the right pair, its
// groove sure and its calibration line seen in the glare on a fifth of its rows (0.2-0.37),
// and the rival rule refused it: the track's unseen groove held the withheld cap, 0.49, on
// its partner's evidence alone, above the rival's lower confidence. A track line with no
// pixel of its own no longer ranks the rival out (TrackingConfig::unseen_coverage): the
// track relocks and is right on 23 of 30 frames (detection alone: 11). With the rule off
// it held the shifted pair to the end, right on none. The test runs both (with the
// acquisition's frame-wide ranking off, which since keeps the track off the shifted pair).
TEST(TrackingEngine, APairShiftedByOneLineWithItsGrooveBeyondTheImageGivesWayToTheRightPair) {
    // Sweep sequence 266 (seed 2): its `synth` options from `seamtrack sweep --per-sequence`.
    const SweepScene sc = sweep_scene(
        "--seed 9503584284968147553 --width 768 --height 576 --focal 2097.36653 --cx 383.5 "
        "--cy 287.5 --camera-height 269.4859761 --pitch 19.11221171 --spacing 35.60159984 "
        "--prior-spacing 35.1960794 --calibration-x -15.76278951 --heading 0 --curvature 0 "
        "--drift 0.02441402547 --travel 4.14004187 --groove engraved --wear 0.4055868332 "
        "--rust 0.4881768212 --scratches 0.812601768 --scratches-parallel 0.35 --glare 0.9437789035 "
        "--flame 0 --noise 2.269945194 --texture 0.6010963839 --nicks 0.4145717606 "
        "--blur 1.089211678 --plate-level 145.4590489 --calibration-width 1.143324056 "
        "--calibration-contrast 42.46378321 --groove-width 0.3144557207 --groove-contrast 47.36618594 "
        "--bevel-width 2.833283111 --kerf 1.087354171 --bevel-contrast 26.25614409 --bevel-sign 1 "
        "--exposure 1.330333293 --vignetting 0 --grinding 0 --motion-blur 5.334234845 "
        "--lateral-osc 0 --lateral-osc-period 20 --lateral-osc-phase 0");
    const int det_right = detect_sweep_scene(sc);
    // Since TrackingConfig::rank_pending_frame_wide the track no longer starts on the shifted
    // pair here at all, and since the detector's unmoved-groove check it leaves it earlier;
    // both are off in the two runs that test the relock, so that the relock still has a
    // shifted track to leave. The engine as configured runs too.
    const SweepScene old = without_unmoved_groove_check(sc);
    TrackingConfig with_cfg;
    with_cfg.rank_pending_frame_wide = false;
    TrackingConfig without_rule = with_cfg;
    without_rule.unseen_coverage = 0;
    const SweepTracking with_rule = track_sweep_scene(old, with_cfg);
    const SweepTracking without = track_sweep_scene(old, without_rule);
    const SweepTracking as_configured = track_sweep_scene(sc, TrackingConfig{});
    std::printf(
        "right on %d of 30 frames, %d relocks (detection alone %d; without the rule: %d right, %d relocks; as "
        "configured: %d right)\n",
        with_rule.right, with_rule.relocks, det_right, without.right, without.relocks, as_configured.right);
    EXPECT_LE(without.right, 3) << "the case did not occur: the track did not hold the shifted pair";
    EXPECT_GE(with_rule.relocks, 1);
    EXPECT_GE(with_rule.right, det_right + 5);
    EXPECT_EQ(with_rule.wrong_asserted, 0);
    EXPECT_GE(as_configured.right, det_right + 5);
    EXPECT_EQ(as_configured.wrong_asserted, 0);
}

// A faint calibration line 0.2 mm wide beside grinding streaks, the plate's spacing 14%
// over the prior, flame 0.82 (sweep sequence 96 of seed 2, a seed the engine was not tuned
// on). On frames 1-3 detection took a streak 75 px right of the line (at 0.09-0.20, its
// groove sure) and the track started there; the streak then held the withheld cap, 0.49,
// as a tracked line the gate does not see (support 0.02-0.37), while detection found the
// line itself, seen on three quarters of its rows, on every other frame: never three
// frames in a row, so the rival rule never relocked. A rival both of whose lines the gate
// sees, against a track whose unsure line it does not, now relocks on its first frame
// (TrackingConfig::rival_clear_to_switch): 26 of 30 right, 6 with it off (as
// rival_to_switch, 3). The test runs both.
TEST(TrackingEngine, ATrackOnAStreakGivesWayToARivalWhoseLinesAreBothSeen) {
    // Sweep sequence 96 (seed 2): its `synth` options from `seamtrack sweep --per-sequence`.
    const SweepScene sc = sweep_scene(
        "--seed 11109520323767623527 --width 1024 --height 768 --focal 2709.521765 --cx 511.5 "
        "--cy 383.5 --camera-height 260.0560046 --pitch 13.72864944 --spacing 33.73828939 "
        "--prior-spacing 29.64119575 --calibration-x -20.00085537 --heading 0 --curvature 0 "
        "--drift 0.02223662189 --travel 1.002893681 --groove bevel --wear 0.1312443933 "
        "--rust 0.1386992276 --scratches 0.7519761408 --scratches-parallel 0.6645681276 "
        "--glare 0.1474787718 --flame 0.8179558233 --noise 2.843554804 --texture 0.5323955551 "
        "--nicks 0.2322175392 --blur 0.4626143238 --plate-level 148.4002716 "
        "--calibration-width 0.2036314664 --calibration-contrast 26.13712243 "
        "--groove-width 0.2988049522 --groove-contrast 45.29637358 --bevel-width 3.970307565 "
        "--kerf 3.833378704 --bevel-contrast 35.67652249 --bevel-sign 1 --exposure 1.15345937 "
        "--vignetting 0 --grinding 0.8391996943 --motion-blur 1.865447794 --lateral-osc 0 "
        "--lateral-osc-period 20 --lateral-osc-phase 0");
    TrackingConfig without_rule;
    without_rule.rival_clear_to_switch = 0;
    const SweepTracking with_rule = track_sweep_scene(sc, TrackingConfig{});
    const SweepTracking without = track_sweep_scene(sc, without_rule);
    std::printf("right on %d of 30 frames, %d relocks (without the rule: %d right, %d relocks)\n", with_rule.right,
                with_rule.relocks, without.right, without.relocks);
    EXPECT_GE(with_rule.right, 24);
    EXPECT_GE(with_rule.relocks, 1);
    EXPECT_LE(without.right, with_rule.right - 10) << "the case did not occur: the rule decides nothing here";
    EXPECT_EQ(with_rule.wrong_asserted, 0);
}

// Two wide lines (calibration 0.97 mm, engraved groove 1.21 mm: 9-12 px) on a path curving at
// -4.4 /m under pitch 18.9 degrees, the spacing 13% under its prior (sweep sequence 179 of
// seed 2, a seed the engine was not tuned on). The calibration line leaves the image at its
// top left corner from frame 14, and the pair is unsure from there. The particle cloud
// weighs edges, and across a line that wide its likelihood is nearly flat: the cloud slid onto
// the groove's left edge while the measurement found its centre, 4 px from it, and the jump
// check (a poorly seen line that moved more than jump_px is not followed) refused the
// measurement frame after frame, also on the top row, where the calibration line was only an
// extrapolation beyond the image. The report was the cloud, 2 to 5 px off from frame 20.
// The check now reads only the rows where the line is in the image, and allows for the
// line's measured half width (TrackingConfig::jump_width_share): 25 frames right, 20 with
// the change off. The test runs both, and checks that the calibration line does leave the
// image.
TEST(TrackingEngine, AWideLineWhoseCloudSitsOnItsEdgeIsFollowedByItsCentre) {
    // Sweep sequence 179 (seed 2): its `synth` options from `seamtrack sweep --per-sequence`.
    const SweepScene sc = sweep_scene(
        "--seed 6456584142178805378 --width 768 --height 576 --focal 2083.320321 --cx 383.5 "
        "--cy 287.5 --camera-height 249.4437229 --pitch 18.94791185 --spacing 29.91036828 "
        "--prior-spacing 34.54999976 --calibration-x -14.95577577 --heading 1.871039714 "
        "--curvature -4.396388399 --drift -0.005905245293 --travel 2.626127357 --groove engraved "
        "--wear 0.2706521129 --rust 0.4474558012 --scratches 0.1833448887 --scratches-parallel 0.35 "
        "--glare 0.252049225 --flame 0 --noise 6.651855852 --texture 0.9529141803 "
        "--nicks 0.4237650926 --blur 0.7022819439 --plate-level 108.9487706 "
        "--calibration-width 0.9739906239 --calibration-contrast 29.94011828 "
        "--groove-width 1.207742405 --groove-contrast 57.69994023 --bevel-width 5.210795036 "
        "--kerf 4.050239485 --bevel-contrast 38.23341016 --bevel-sign -1 --exposure 1.8 "
        "--vignetting 0.7177948062 --grinding 0 --motion-blur 2.036539806 --lateral-osc 0.1431603933 "
        "--lateral-osc-period 15.11665142 --lateral-osc-phase 137.2534803");
    {
        // The case: on the last frame the calibration line is outside the image on most rows.
        const SceneFrame last = SceneGenerator(sc.spec, sc.seed).render(29);
        int outside = 0;
        for (double x : last.truth_x[kCalibration]) outside += !(x >= 0 && x < sc.spec.camera.width);
        ASSERT_GT(outside, static_cast<int>(last.truth_x[kCalibration].size()) / 2);
    }
    TrackingConfig without_rule;
    without_rule.jump_width_share = 0;
    const SweepTracking with_rule = track_sweep_scene(sc, TrackingConfig{});
    const SweepTracking without = track_sweep_scene(sc, without_rule);
    std::printf("right on %d of 30 frames (without the change: %d)\n", with_rule.right, without.right);
    EXPECT_GE(with_rule.right, 24);
    EXPECT_LE(without.right, with_rule.right - 3) << "the case did not occur: the change decides nothing here";
    EXPECT_EQ(with_rule.wrong_asserted, 0);
}

// An engraved groove 1.49 mm (12 px) wide, the widest the sweep draws, on an over-exposed
// plate (gain 1.8) with noise 7.4 (sweep sequence 91 of seed 1). On frame 27 the ridge
// centring left the track's groove 2 px left of its centre; the full-resolution template
// (10 px either side of the model) then ended before the groove's right edge, showed a
// lone edge, and the fit took the left edge as a step: 5.5 px off, asserted at 0.99, and
// the track followed it off the line on the last frames. A lone edge is now looked at again
// over the profiles' whole span for an opposite edge beyond the template's end
// (SubpixelFitter::other_edge_beyond, DetectorConfig::wide_second_look): 30 frames right,
// none asserted wrong; without it 25, and frame 27 asserted wrong. The test runs both.
TEST(TrackingEngine, AWideGrooveWhoseFarEdgeLiesBeyondTheTemplateIsNotTakenForAStep) {
    // Sweep sequence 91 (seed 1): its `synth` options from `seamtrack sweep --per-sequence`.
    SweepScene sc = sweep_scene(
        "--seed 15145564300737877135 --width 640 --height 480 --focal 1887.461169 --cx 319.5 "
        "--cy 239.5 --camera-height 235.8495495 --pitch 16.85323857 --spacing 31.80257778 "
        "--prior-spacing 31.33821815 --calibration-x -17.64257625 --heading -8.298504389 "
        "--curvature 0 --drift 0.5854818093 --travel 3.878819068 --groove engraved "
        "--wear 0.2722654964 --rust 0.02604769798 --scratches 0.1460053945 --scratches-parallel 0.35 "
        "--glare 0.6351995626 --flame 0 --noise 7.355764523 --texture 0.921418203 "
        "--nicks 0.05650150825 --blur 0.741793491 --plate-level 84.65305488 "
        "--calibration-width 0.2109452162 --calibration-contrast 50.59718059 "
        "--groove-width 1.486710338 --groove-contrast 57.13040948 --bevel-width 7.45784016 "
        "--kerf 4.343840446 --bevel-contrast 27.79722763 --bevel-sign -1 --exposure 1.8 "
        "--vignetting 0 --grinding 0 --motion-blur 0 --lateral-osc 0 --lateral-osc-period 20 "
        "--lateral-osc-phase 0");
    const SweepTracking with_look = track_sweep_scene(sc, TrackingConfig{});
    sc.detector.wide_second_look = false;
    const SweepTracking without = track_sweep_scene(sc, TrackingConfig{});
    std::printf("right on %d of 30 frames, %d asserted wrong (without the second look: %d right, %d asserted wrong)\n",
                with_look.right, with_look.wrong_asserted, without.right, without.wrong_asserted);
    EXPECT_GE(with_look.right, 29);
    EXPECT_EQ(with_look.wrong_asserted, 0);
    EXPECT_GE(without.wrong_asserted, 1) << "the case did not occur: no step was asserted on the groove's edge";
    EXPECT_LE(without.right, with_look.right - 3);
}

// A bevel groove on a path curving at 2.8 /m under pitch 19.8 degrees, 1280x1024, fast
// lateral motion (sweep sequence 146 of seed 2, a seed the engine was not tuned on): the
// groove leaves the image at its bottom right corner from frame 19. On frame 19 the track
// placed it on the 13 of 21 rows it still read there (a tenth of the image height, under
// an SNR of 1.3) 4 px off, and asserted it at 0.99; detection alone withheld it. A line
// seen along less than a quarter of the rows read is now less "seen" by the gate
// (GrooveDetector, assess_lines: smoothstep(0.08, 0.25) of the inlier rows' share), and
// nothing wrong is asserted: 22 frames right, none asserted wrong (without it, 19 right
// and frame 19 asserted 4 px off).
TEST(TrackingEngine, AGrooveSeenOnlyInAnImageCornerIsNotAssertedOff) {
    // Sweep sequence 146 (seed 2): its `synth` options from `seamtrack sweep --per-sequence`.
    const SweepScene sc = sweep_scene(
        "--seed 3334599867911508391 --width 1280 --height 1024 --focal 3674.528039 --cx 639.5 "
        "--cy 511.5 --camera-height 243.9795548 --pitch 19.804954 --spacing 38.85109366 "
        "--prior-spacing 40.01112992 --calibration-x -19.42707966 --heading -1.937649187 "
        "--curvature 2.798601207 --drift 0.0005290052512 --travel 4.275190661 --groove bevel "
        "--calibration-dark --wear 0.04446049757 --rust 0.4472469142 --scratches 0.3672830734 "
        "--scratches-parallel 0.35 --glare 0.5486206841 --flame 0 --noise 6.885957279 "
        "--texture 0.5552082783 --nicks 0.2896759977 --blur 0.4712820096 --plate-level 113.7751707 "
        "--calibration-width 0.3465676188 --calibration-contrast 49.91680593 "
        "--groove-width 0.4409755806 --groove-contrast 54.45839213 --bevel-width 3.496088503 "
        "--kerf 2.970404051 --bevel-contrast 50.95522981 --bevel-sign 1 --exposure 0.5565747572 "
        "--vignetting 0 --grinding 0 --motion-blur 3.879294245 --lateral-osc 0 "
        "--lateral-osc-period 20 --lateral-osc-phase 0");
    const SweepTracking r = track_sweep_scene(sc, TrackingConfig{});
    std::printf("right on %d of 30 frames, %d asserted while wrong\n", r.right, r.wrong_asserted);
    EXPECT_EQ(r.wrong_asserted, 0);
    EXPECT_GE(r.right, 21);
}

// A wide bevel groove and a faint scribed line 0.3 mm wide under a glare, the spacing 15%
// over its prior, the path weaving sideways by 5.1 mm every 14 frames: up to 15 px a frame
// (sweep sequence 265 of seed 2, a seed the engine was not tuned on). On frame 21 the weave
// reverses while only the calibration line is sure: the groove's frame was partly seen, and
// the velocity, taught nothing, only decayed, so the next prediction went on the old way,
// 13 px from the lines, beyond the narrowed search; the track was lost for 7 frames while
// detection alone took a pair 75-120 px off. The sure line's move now teaches the lateral
// velocity on such a frame (ParticleTracker::coast, ParticleOptions::partial_velocity_gain).
// With it switched off (0) the test runs the old engine too.
TEST(TrackingEngine, ALateralReversalSeenThroughOneSureLineIsFollowed) {
    // Sweep sequence 265 (seed 2): its `synth` options from `seamtrack sweep --per-sequence`.
    const SweepScene sc = sweep_scene(
        "--seed 2337576286022733576 --width 768 --height 576 --focal 1841.503642 --cx 383.5 --cy "
        "287.5 --camera-height 272.4443236 --pitch 11.59261125 --spacing 35.77482119 --prior-spacing "
        "31.23111323 --calibration-x -12.64395766 --heading 0 --curvature 0 --drift -0.03360973831 "
        "--travel 1.237703075 --groove bevel --wear 0.1455622033 --rust 0.7649823407 --scratches "
        "0.7023049649 --scratches-parallel 0.35 --glare 0.7161647073 --flame 0 --noise 4.746633443 "
        "--texture 0.903625817 --nicks 0.2648846073 --blur 0.5324609841 --plate-level 128.8429769 "
        "--calibration-width 0.3061997797 --calibration-contrast 40.52827785 --groove-width "
        "0.8161573192 --groove-contrast 87.86181906 --bevel-width 10.82550767 --kerf 0.8482839809 "
        "--bevel-contrast 25.28738508 --bevel-sign -1 --exposure 1.476047399 --vignetting "
        "0.7132051094 --grinding 0 --motion-blur 0 --lateral-osc 5.118102807 --lateral-osc-period "
        "14.45423516 --lateral-osc-phase 317.2139022");
    TrackingConfig without_rule;
    without_rule.particles.partial_velocity_gain = 0;
    // The rule on the detector it was written against (since the unmoved-groove check,
    // detection alone finds the groove on the frames where the weave reverses), and as
    // configured.
    const SweepScene old = without_unmoved_groove_check(sc);
    const SweepTracking with_rule = track_sweep_scene(old, TrackingConfig{});
    const SweepTracking without = track_sweep_scene(old, without_rule);
    const SweepTracking as_configured = track_sweep_scene(sc, TrackingConfig{});
    std::printf("right on %d of 30 frames, %d lost (without the rule: %d right, %d lost; as configured: %d right)\n",
                with_rule.right, with_rule.lost, without.right, without.lost, as_configured.right);
    EXPECT_GE(as_configured.right, with_rule.right);
    EXPECT_EQ(as_configured.wrong_asserted, 0);
    EXPECT_GE(with_rule.right, 26);
    EXPECT_LE(without.right, with_rule.right - 4) << "the case did not occur: the rule decides nothing here";
    EXPECT_EQ(with_rule.wrong_asserted, 0);
}

// An engraved groove 1.2 mm (about 10 px) wide on a path curving at -4.4 /m, seen at a
// 19 degree pitch and gain 1.8, moving sideways 9-12 px a frame; the plate's spacing is 13%
// under its prior, 20-25% under it at the middle row once the heading has grown (sweep
// sequence 179 of seed 2, a seed the engine was not tuned on). The track, lagging the
// quickening lateral move, found the groove on its right edge, 6 px off; the ridge-centre
// step (GrooveDetector, recentre_lines) moved it onto the centre, but checked the spacing
// that left against the prior's, more than twice the prior's width away, and undid it; the
// track held the edge for 10 frames. While tracking, the check is now against the track's
// own spacing: frames 16-18, which the lag made wrong, are right.
TEST(TrackingEngine, AWideGrooveTrackedOnItsEdgeIsCentredThoughTheSpacingIsFarFromItsPrior) {
    // Sweep sequence 179 (seed 2): its `synth` options from `seamtrack sweep --per-sequence`.
    const SweepScene sc = sweep_scene(
        "--seed 6456584142178805378 --width 768 --height 576 --focal 2083.320321 --cx 383.5 --cy "
        "287.5 --camera-height 249.4437229 --pitch 18.94791185 --spacing 29.91036828 --prior-spacing "
        "34.54999976 --calibration-x -14.95577577 --heading 1.871039714 --curvature -4.396388399 "
        "--drift -0.005905245293 --travel 2.626127357 --groove engraved --wear 0.2706521129 --rust "
        "0.4474558012 --scratches 0.1833448887 --scratches-parallel 0.35 --glare 0.252049225 --flame "
        "0 --noise 6.651855852 --texture 0.9529141803 --nicks 0.4237650926 --blur 0.7022819439 "
        "--plate-level 108.9487706 --calibration-width 0.9739906239 --calibration-contrast "
        "29.94011828 --groove-width 1.207742405 --groove-contrast 57.69994023 --bevel-width "
        "5.210795036 --kerf 4.050239485 --bevel-contrast 38.23341016 --bevel-sign -1 --exposure 1.8 "
        "--vignetting 0.7177948062 --grinding 0 --motion-blur 2.036539806 --lateral-osc 0.1431603933 "
        "--lateral-osc-period 15.11665142 --lateral-osc-phase 137.2534803");
    const SceneSpec& s = sc.spec;
    const DetectorConfig& cfg = sc.detector;
    SceneGenerator gen(s, sc.seed);
    TrackingEngine eng = engine_told_the_travel(s, cfg);
    const double tol = scorer_tol(s);
    const double y0 = 0.5 * (s.camera.height - 1);
    ASSERT_GE(s.groove_width_mm / cfg.camera.mm_per_px(y0), 8.0)
        << "precondition: a groove wider than its edges' reach";
    for (int n = 0; n <= 18; ++n) {
        const SceneFrame f = gen.render(n);
        const Measurement m = eng.process(f.image, n);
        if (n < 16) continue;
        // The prior's horizontal spacing at the middle row, at the slope of the lines there
        // (GrooveDetector's spacing_for), against the spacing reported, in the prior's widths.
        const double mu = cfg.line_spacing_mm / cfg.camera.mm_per_px(y0) * std::sqrt(1 + m.model.b * m.model.b);
        const double sigma = std::max(3.0, cfg.spacing_sigma_rel * mu);
        ASSERT_GT(std::abs(m.model.a[kGroove] - m.model.a[kCalibration] - mu), 2.0 * sigma)
            << "precondition: frame " << n << ": the spacing within twice the prior's width of it";
        EXPECT_LE(mean_error(m.model, f, kGroove), tol) << "frame " << n << ": the groove held off its centre";
        EXPECT_TRUE(both_right(m.model, f, tol)) << "frame " << n;
    }
}
