// The whole detector on generated scenes with known truth, and on frames
// without lines, which must not produce confident inventions.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "sim/scene_generator.hpp"
#include "tests/support/sweep_scenes.hpp"
#include "tests/support/vision_scenes.hpp"
#include "vision/groove_detector.hpp"

using namespace seamtrack::vision;
using seamtrack::test::both_right;
using seamtrack::test::centred_camera;
using seamtrack::test::detector_config_for;
using seamtrack::test::mean_error;
using seamtrack::test::pair_asserted;
using seamtrack::test::sweep_scene;
using seamtrack::test::SweepScene;

namespace {

// Detection alone, a fresh frame id per frame, over frames 0..29 of a sweep sequence's scene
// with its own prior spacing: the frames with both lines right (2 px, as the scorer counts at
// 640-768 px), those among the first five, and the frames asserted while wrong.
struct SweepDetection {
    int right = 0, first_five = 0, wrong_asserted = 0;
};
// The same for several detector configurations on one rendering of the frames (a 1280x1024
// scene takes longer to render than to detect).
std::vector<SweepDetection> detect_sweep_scene(const SweepScene& sc, const std::vector<DetectorConfig>& cfgs) {
    SceneGenerator gen(sc.spec, sc.seed);
    std::vector<std::unique_ptr<GrooveDetector>> dets;
    dets.reserve(cfgs.size());
    for (const DetectorConfig& c : cfgs) dets.push_back(std::make_unique<GrooveDetector>(c));
    std::vector<SweepDetection> rs(cfgs.size());
    for (int n = 0; n < 30; ++n) {
        const SceneFrame f = gen.render(n);
        for (std::size_t i = 0; i < dets.size(); ++i) {
            const Measurement m = dets[i]->detect(f.image, static_cast<std::uint64_t>(n));
            const bool ok = m.found && both_right(m.model, f, 2.0);
            rs[i].right += ok;
            rs[i].first_five += ok && n < 5;
            rs[i].wrong_asserted += !ok && m.found && pair_asserted(m);
        }
    }
    return rs;
}
SweepDetection detect_sweep_scene(const SweepScene& sc) { return detect_sweep_scene(sc, {sc.detector}).front(); }

}  // namespace

TEST(GrooveDetector, PlacesBothLinesSubPixelOnCleanScenes) {
    for (GrooveStyle style : {GrooveStyle::kEngraved, GrooveStyle::kBevel})
        for (double pitch : {0.0, 10.0}) {
            SceneSpec s;
            s.camera = centred_camera(640, 480, pitch, 260);
            s.groove = style;
            s.rust = 0; s.scratches = 0; s.glare = 0; s.calibration_wear = 0; s.noise_sigma = 2;
            SceneGenerator gen(s, 3);
            GrooveDetector det(detector_config_for(s));
            const SceneFrame f = gen.render(0);
            const Measurement m = det.detect(f.image, 0);
            ASSERT_TRUE(m.found);
            EXPECT_LT(mean_error(m.model, f, kCalibration), 0.3) << "pitch " << pitch << " style " << int(style);
            EXPECT_LT(mean_error(m.model, f, kGroove), 0.3) << "pitch " << pitch << " style " << int(style);
            EXPECT_GT(m.confidence[kCalibration], 0.8);
            EXPECT_GT(m.confidence[kGroove], 0.8);
        }
}

TEST(GrooveDetector, CurvedPathAndHighResolution) {
    SceneSpec s;
    s.camera = centred_camera(1280, 1024, 8, 260);
    s.curvature_per_m = 3.0;
    s.heading_deg = 4;
    SceneGenerator gen(s, 11);
    GrooveDetector det(detector_config_for(s));
    const SceneFrame f = gen.render(5);
    const Measurement m = det.detect(f.image, 5);
    ASSERT_TRUE(m.found);
    EXPECT_LT(mean_error(m.model, f, kCalibration), 1.0);
    EXPECT_LT(mean_error(m.model, f, kGroove), 1.0);
}

TEST(GrooveDetector, MillimetreOutputsAtTheTorchRow) {
    SceneSpec s;
    s.camera = centred_camera(640, 480, 0, 260);
    s.rust = 0; s.scratches = 0; s.glare = 0;
    s.line_spacing_mm = 35;
    s.calibration_x_mm = -17;
    SceneGenerator gen(s, 5);
    DetectorConfig c = detector_config_for(s);
    c.torch_row = 479;
    GrooveDetector det(c);
    const SceneFrame f = gen.render(0);
    const Measurement m = det.detect(f.image, 0);
    ASSERT_TRUE(m.found);
    EXPECT_NEAR(m.offset_mm[kCalibration], f.lateral_mm[kCalibration], 0.1);
    EXPECT_NEAR(m.spacing_mm, 35.0, 0.1);
    EXPECT_NEAR(m.heading_deg, f.heading_deg, 0.5);
    // The torch on the bottom row (an image border) must still give a finite curvature.
    ASSERT_TRUE(std::isfinite(m.curvature_per_m));
    EXPECT_NEAR(m.curvature_per_m, 0.0, 3.0);
}

TEST(GrooveDetector, NoLinesMeansLowConfidence) {
    SceneSpec s;
    s.camera = centred_camera(640, 480, 5, 260);
    s.lines_visible = false;
    s.rust = 0.8; s.scratches = 0.8; s.glare = 0.5;
    SceneGenerator gen(s, 9);
    GrooveDetector det(detector_config_for(s));
    for (std::uint64_t n = 0; n < 5; ++n) {
        const Measurement m = det.detect(gen.render(n).image, n);
        EXPECT_LT(std::min(m.confidence[0], m.confidence[1]), 0.5) << "blank plate frame " << n;
    }
    for (int v : {0, 255, 128}) {
        const cv::Mat flat(480, 640, CV_8UC1, cv::Scalar(v));
        const Measurement m = det.detect(flat, 1);
        EXPECT_LT(m.confidence[0], 0.5) << "flat " << v;
        EXPECT_LT(m.confidence[1], 0.5) << "flat " << v;
    }
}

TEST(GrooveDetector, WrongInputIsRefusedNotCrashed) {
    SceneSpec s;
    s.camera = centred_camera(640, 480, 0, 260);
    GrooveDetector det(detector_config_for(s));
    EXPECT_FALSE(det.detect(cv::Mat(), 0).found);
    EXPECT_FALSE(det.detect(cv::Mat(100, 100, CV_8UC1, cv::Scalar(0)), 0).found);
    EXPECT_FALSE(det.detect(cv::Mat(480, 640, CV_8UC3, cv::Scalar(0)), 0).found);
}

TEST(GrooveDetector, DeterministicForSeedAndFrame) {
    SceneSpec s;
    s.camera = centred_camera(640, 480, 12, 260);
    s.curvature_per_m = 2;
    SceneGenerator gen(s, 4);
    const SceneFrame f = gen.render(2);
    GrooveDetector d1(detector_config_for(s)), d2(detector_config_for(s));
    d2.detect(gen.render(7).image, 7);  // different history must not matter
    const Measurement a = d1.detect(f.image, 2), b = d2.detect(f.image, 2);
    EXPECT_EQ(a.model.a, b.model.a);
    EXPECT_EQ(a.model.b, b.model.b);
    EXPECT_EQ(a.confidence, b.confidence);
}

TEST(GrooveDetector, ParallelScratchBesideTheLineIsNotAssertedAsTheLine) {
    // A scratch brighter than the scribed line, parallel to it 9 px away over 60% of the
    // height: from one frame either could be the line, so the detector may pick either,
    // but it must not claim the wrong one with confidence.
    SceneSpec s;
    s.camera = centred_camera(640, 480, 0, 260);
    s.scratches = 0;
    s.rust = 0.4;
    s.glare = 0.3;
    SceneGenerator gen(s, 8);
    GrooveDetector det(detector_config_for(s));
    int on_line = 0, on_scratch_unsure = 0;
    for (std::uint64_t n = 5; n < 15; ++n) {
        SceneFrame f = gen.render(n);
        const int x0 = static_cast<int>(std::lround(f.truth_x[kCalibration][40] + 9));
        const int x1 = static_cast<int>(std::lround(f.truth_x[kCalibration][330] + 9));
        ASSERT_TRUE(x0 > 0 && x0 < f.image.cols && x1 > 0 && x1 < f.image.cols) << "scratch outside the image, frame " << n;
        cv::line(f.image, {x0, 40}, {x1, 330}, cv::Scalar(250), 3, cv::LINE_AA);
        const Measurement m = det.detect(f.image, n);
        // Every frame: on the line, or not claiming it.
        const double e = mean_error(m.model, f, kCalibration);
        EXPECT_TRUE(e <= 2.0 || m.confidence[kCalibration] < 0.5)
            << "frame " << n << ": calibration error " << e << " px at confidence " << m.confidence[kCalibration];
        on_line += e <= 2.0;
        on_scratch_unsure += e > 2.0 && m.confidence[kCalibration] < 0.5;
    }
    std::printf("on the line %d, elsewhere and unsure %d of 10 frames\n", on_line, on_scratch_unsure);
}

// An engraved groove or a scribed line up to 1.5 mm wide is wider than the sub-pixel
// template at 640x480 (about 10 px edge to edge): the coarse levels, which see edges,
// sit on one of its edges, and the engine must still report the centre (the truth),
// not an edge half a width away with full confidence.
TEST(GrooveDetector, WideEngravedGrooveAndWideScribedLineAreCentred) {
    int checked = 0;
    for (double width : {1.2, 1.5})
        for (bool bright : {true, false})
            for (std::uint64_t seed : {5u, 6u}) {
                SceneSpec s;
                s.camera = centred_camera(640, 480, 6, 260);
                s.groove = GrooveStyle::kEngraved;
                s.groove_width_mm = width;
                s.calibration_width_mm = width;
                s.calibration_bright = bright;
                s.noise_sigma = 3;
                SceneGenerator gen(s, seed);
                GrooveDetector det(detector_config_for(s));
                const SceneFrame f = gen.render(0);
                const Measurement m = det.detect(f.image, 0);
                ASSERT_TRUE(m.found) << width << " mm, seed " << seed;
                EXPECT_LT(mean_error(m.model, f, kCalibration), 1.0)
                    << width << " mm, bright " << bright << ", seed " << seed;
                EXPECT_LT(mean_error(m.model, f, kGroove), 1.0)
                    << width << " mm, bright " << bright << ", seed " << seed;
                ++checked;
            }
    EXPECT_EQ(checked, 8);
}

// At 1024x768 a 1.4 mm line is ~15 px wide: its two edges are two peaks of the coarse
// profile, and the second must not count as a rival line (which made the engine shy:
// right on every frame, asserted on none).
TEST(GrooveDetector, AWideLinesOtherEdgeIsNotARival) {
    int checked = 0;
    for (std::uint64_t seed : {2u, 3u, 4u}) {
        SceneSpec s;
        s.camera = centred_camera(1024, 768, 0, 260);
        s.groove = GrooveStyle::kEngraved;
        s.groove_width_mm = 1.4;
        s.calibration_width_mm = 1.4;
        s.noise_sigma = 3;
        s.rust = 0.2; s.scratches = 0.2; s.glare = 0.2;
        SceneGenerator gen(s, seed);
        GrooveDetector det(detector_config_for(s));
        const SceneFrame f = gen.render(0);
        const Measurement m = det.detect(f.image, 0);
        ASSERT_TRUE(m.found) << "seed " << seed;
        EXPECT_LT(mean_error(m.model, f, kCalibration), 1.0) << "seed " << seed;
        EXPECT_LT(mean_error(m.model, f, kGroove), 1.0) << "seed " << seed;
        EXPECT_GE(m.confidence[kCalibration], 0.5) << "seed " << seed;
        EXPECT_GE(m.confidence[kGroove], 0.5) << "seed " << seed;
        ++checked;
    }
    EXPECT_EQ(checked, 3);
}

// Lines 0.23 and 0.25 mm wide (about 1.3 px) under 4.5 px of motion blur, sensor noise 6.4
// and a flame (sweep sequence 201): at the 1/4 level the lines are sub-pixel and their
// edges drown in the rust and the flame, so the vote there finds no cluster on most
// frames; voted on the 1/2-level edges instead (docs/algorithm.md section 4) they are found. With the 1/4-level vote alone, detection
// placed both lines on 8 of these 30 frames and asserted 6.
TEST(GrooveDetector, ThinLinesUnderMotionBlurAreFoundFromTheHalfLevelVote) {
    SceneSpec s;
    s.camera.width = 768;
    s.camera.height = 576;
    s.camera.focal_px = 2034.03;
    s.camera.cx = 383.5;
    s.camera.cy = 287.5;
    s.camera.height_mm = 250.69;
    s.camera.pitch_deg = 5.18;
    s.line_spacing_mm = 32.26;
    s.calibration_x_mm = -21.16;
    s.drift_mm_per_frame = -0.0038;
    s.travel_mm_per_frame = 0.87;
    s.groove = GrooveStyle::kEngraved;
    s.calibration_wear = 0.32;
    s.rust = 0.59;
    s.scratches = 0.21;
    s.glare = 0.54;
    s.flame = 0.96;
    s.noise_sigma = 6.37;
    s.texture = 0.95;
    s.nicks = 0.24;
    s.blur_px = 0.81;
    s.plate_level = 93.37;
    s.calibration_width_mm = 0.233;
    s.calibration_contrast = 58.95;
    s.groove_width_mm = 0.249;
    s.groove_contrast = 44.72;
    s.exposure_gain = 1.194;
    s.motion_blur_px = 4.53;
    SceneGenerator gen(s, 16909409861588674062ULL);
    DetectorConfig cfg = detector_config_for(s);
    cfg.line_spacing_mm = 33.49;  // the prior, 4% off the plate's spacing
    GrooveDetector det(cfg);
    int right = 0, asserted = 0;
    for (std::uint64_t n = 0; n < 30; ++n) {
        const SceneFrame f = gen.render(n);
        const Measurement m = det.detect(f.image, n);
        const bool ok = mean_error(m.model, f, kCalibration) <= 2.0 && mean_error(m.model, f, kGroove) <= 2.0;
        const bool sure = m.confidence[kCalibration] >= 0.5 && m.confidence[kGroove] >= 0.5;
        EXPECT_TRUE(ok || !sure) << "frame " << n << ": asserted a wrong pair";
        right += ok;
        asserted += ok && sure;
    }
    std::printf("both lines right on %d of 30 frames, asserted on %d\n", right, asserted);
    EXPECT_GE(right, 18);
    EXPECT_GE(asserted, 14);
}

// A bright bevel under an over-exposure (gain 1.77) and a strong glare (sweep sequence 83):
// on about half the rows the plate and the bevel are both clipped at 255, so the groove's
// truth (the bevel's edge facing the calibration line) cannot be seen there, while the
// bevel's far edge (bright bevel to the darker kerf) is sharp on every row, 25 px
// (3.2 mm) further out, where the spacing prior (13% above the plate's) also puts it.
// When the facing-edge search counted the clipped rows, their flat profiles outvoted the
// rows that show the facing edge, and detection asserted the far edge on 23 of 30 frames
// (right on 5); it now leaves those rows out (docs/algorithm.md section 7) and is right
// on 26, asserting none of them wrong.
TEST(GrooveDetector, ABevelWashedOutOnMostRowsIsNotTakenAtItsFarEdge) {
    const SceneSpec s = seamtrack::test::washed_out_bright_bevel();
    SceneGenerator gen(s, seamtrack::test::kWashedOutBrightBevelSeed);
    GrooveDetector det(seamtrack::test::washed_out_bright_bevel_config());
    int right = 0, far_edge = 0;
    for (std::uint64_t n = 0; n < 30; ++n) {
        const SceneFrame f = gen.render(n);
        const Measurement m = det.detect(f.image, n);
        const double eg = mean_error(m.model, f, kGroove);
        const bool ok = mean_error(m.model, f, kCalibration) <= 2.0 && eg <= 2.0;
        const bool sure = m.confidence[kCalibration] >= 0.5 && m.confidence[kGroove] >= 0.5;
        EXPECT_TRUE(ok || !sure) << "frame " << n << ": asserted a wrong pair (groove " << eg << " px off)";
        right += ok;
        far_edge += std::abs(eg - 25.0) < 3.0;
    }
    std::printf("both lines right on %d of 30 frames; groove on the bevel's far edge on %d\n", right, far_edge);
    EXPECT_GE(right, 22);
}

// A bright bevel band 11 mm wide (sweep sequence 198: a wide bevel, the plate's spacing 14%
// below the prior). The coarse levels sit on the band's far edge (bright bevel to dark kerf,
// its strongest edge, as near the prior as the facing edge); the full-resolution step moves
// the groove onto the facing edge, the truth. The far edge is the groove's own structure,
// not a rival: the groove is asserted there. Before the ambiguity was taken where the
// groove ends up (and the groove's own band reached max_bevel_width_mm), the far edge
// counted as a rival stronger than the line, and the groove was withheld on every frame.
TEST(GrooveDetector, AWideBevelsFarEdgeIsNotARivalOfItsFacingEdge) {
    int right = 0, asserted = 0, checked = 0;
    for (std::uint64_t seed : {5u, 6u, 7u}) {
        SceneSpec s;
        s.camera = centred_camera(1024, 768, 0, 260);
        seamtrack::test::remove_distractors(s);
        s.groove = GrooveStyle::kBevel;
        s.bevel_width_mm = 11.0;
        s.gap_width_mm = 2.7;
        s.bevel_contrast = 40;
        s.bevel_sign = 1;
        s.line_spacing_mm = 36.0;
        s.noise_sigma = 4;
        SceneGenerator gen(s, seed);
        DetectorConfig cfg = detector_config_for(s);
        cfg.line_spacing_mm = 41.6;  // the prior, 14% above the plate's spacing
        GrooveDetector det(cfg);
        for (std::uint64_t n = 0; n < 4; ++n) {
            const SceneFrame f = gen.render(n);
            const Measurement m = det.detect(f.image, n);
            const bool ok = mean_error(m.model, f, kCalibration) <= 2.0 && mean_error(m.model, f, kGroove) <= 2.0;
            const bool sure = m.confidence[kCalibration] >= 0.5 && m.confidence[kGroove] >= 0.5;
            EXPECT_TRUE(ok || !sure) << "seed " << seed << " frame " << n << ": a wrong pair asserted";
            right += ok;
            asserted += ok && sure;
            ++checked;
        }
    }
    ASSERT_EQ(checked, 12);
    EXPECT_GE(right, 11);
    EXPECT_GE(asserted, 10);
}

// A band of strong parallel streaks (grinding marks) beside faint lines (sweep sequence 86,
// where a band of parallel scratches held the six strongest peaks of the offset profile):
// every starting point of the offset search sat in the band, and no search reached the
// lines. Peaks within a few percent of the spacing of a stronger one are now one place, so
// the lines get starting points of their own.
TEST(GrooveDetector, ABandOfStreaksDoesNotTakeEveryStartingPoint) {
    int right = 0, checked = 0;
    for (std::uint64_t seed : {21u, 22u, 23u, 24u}) {
        SceneSpec s;
        s.camera = centred_camera(768, 576, 0, 260);
        seamtrack::test::remove_distractors(s);
        s.calibration_contrast = 22;
        s.groove_contrast = 30;
        s.noise_sigma = 3;
        SceneGenerator gen(s, seed);
        GrooveDetector det(detector_config_for(s));
        SceneFrame f = gen.render(0);
        const double xg = f.truth_x[kGroove][288];
        ASSERT_TRUE(std::isfinite(xg));
        // Eight bright streaks 9 px apart, from 40 px right of the groove.
        for (int i = 0; i < 8; ++i) {
            const int x = static_cast<int>(xg) + 40 + 9 * i;
            if (x >= 766) break;
            cv::line(f.image, {x, 0}, {x, 575}, cv::Scalar(255), 2);
        }
        const Measurement m = det.detect(f.image, 0);
        const bool ok = m.found && both_right(m.model, f, 2.0);
        right += ok;
        ++checked;
    }
    ASSERT_EQ(checked, 4);
    EXPECT_EQ(right, 4);
}

// A pair shifted by one line: its calibration line on the groove, its groove one spacing
// further right, beyond the image edge. No row of that groove is in the image, and score.py
// scores such a line wrong wherever its truth is in the image: its confidence is 0. The
// fitted model alone gave it 0.49 here (0.36 on sweep sequence 272) from its partner's
// evidence, and on that sequence such a pair outranked the right one, whose calibration
// line is seen on a fifth of its rows at 0.2-0.3 (GrooveDetector::Impl::assess_lines).
TEST(GrooveDetector, ALineWhollyOutsideTheImageHasNoConfidence) {
    SceneSpec s;
    s.camera = centred_camera(640, 480, 8.0, 260);
    s.rust = 0;
    s.scratches = 0;
    s.glare = 0;
    s.calibration_wear = 0;
    s.noise_sigma = 2;
    SceneGenerator gen(s, 3);
    GrooveDetector det(detector_config_for(s));
    const SceneFrame f = gen.render(0);
    const Measurement m = det.detect(f.image, 0);
    ASSERT_TRUE(m.found);
    ASSERT_TRUE(both_right(m.model, f, 2.0));
    LinePairModel shifted = m.model;
    shifted.a = {m.model.a[kGroove], 2.0 * m.model.a[kGroove] - m.model.a[kCalibration]};
    for (double y : {0.0, 239.5, 479.0}) ASSERT_GE(shifted.x(kGroove, y), 640.0) << "precondition: out of view";
    const Measurement a = det.assess(f.image, 1, shifted);
    ASSERT_TRUE(a.found);
    EXPECT_GT(a.confidence[kCalibration], 0.5);  // the groove, seen on every row
    EXPECT_EQ(a.confidence[kGroove], 0.0f);
    EXPECT_LT(pair_rank(a), pair_rank(m));
}

// A glare clips the plate around the groove on all but the top quarter of its rows, beside
// a rusted plate, with the spacing 14.5% wider than its prior (sweep sequence 258). On the
// offset profile the groove's peak was weaker than the rust's broad stretches: it was never a
// starting point, and the search put the groove where the prior alone puts it, inside the
// glare. The search now weighs each offset's rise over its local background (docs/
// algorithm.md section 5): before, 0 of 30 frames were right.
TEST(GrooveDetector, ALineSeenOnAQuarterOfItsRowsIsNotPlacedByThePriorAlone) {
    // Sweep sequence 258 (seed 1): its `synth` options from `seamtrack sweep --per-sequence`.
    const SweepScene sc = sweep_scene(
        "--seed 17158635048186640148 --width 640 --height 480 --focal 1744.095286 --cx 319.5 "
        "--cy 239.5 --camera-height 246.543905 --pitch 7.519660452 --spacing 34.91918912 "
        "--prior-spacing 30.49381159 --calibration-x -22.02736897 --heading 0 --curvature 0 "
        "--drift 0.02943291325 --travel 4.643954998 --groove bevel --calibration-dark "
        "--wear 0.207326094 --rust 0.8974619813 --scratches 0.3645036863 --scratches-parallel 0.35 "
        "--glare 0.9800004126 --flame 0 --noise 3.09172024 --texture 0.8151540673 "
        "--nicks 0.1628514237 --blur 0.418716454 --plate-level 89.43189509 "
        "--calibration-width 0.2800941373 --calibration-contrast 35.48515209 "
        "--groove-width 1.186499043 --groove-contrast 83.60604715 --bevel-width 4.619926519 "
        "--kerf 3.3016925 --bevel-contrast 40.06948425 --bevel-sign -1 --exposure 1.8 --vignetting 0 "
        "--grinding 0.295366197 --motion-blur 2.710669473 --lateral-osc 0 --lateral-osc-period 20 "
        "--lateral-osc-phase 0");
    const SweepDetection r = detect_sweep_scene(sc);  // the prior spacing: 30.49381159 mm
    std::printf("right on %d of 30 frames\n", r.right);
    EXPECT_GE(r.right, 5);
    EXPECT_EQ(r.wrong_asserted, 0);
}

// A glare clips the plate white around the calibration line on 70% of its rows, with both
// lines dark, 0.3 mm wide and motion-blurred, and the spacing 11% under its prior (sweep
// sequence 93). Each line's template is the median of its rows' profiles: the clipped rows
// flattened it, the right pair's verification found no template and was refused, and the
// detector took the pair shifted by one line (the groove as calibration line). Rows clipped
// white across the whole span are now left out of a template where they are a quarter of
// its rows or more (SubpixelFitter::build_template; docs/algorithm.md section 7): before,
// 6 of 30 frames were right.
TEST(GrooveDetector, ALineClippedWhiteOnMostRowsIsPlacedFromTheOthers) {
    // Sweep sequence 93 (seed 1): its `synth` options from `seamtrack sweep --per-sequence`.
    const SweepScene sc = sweep_scene(
        "--seed 17413792222138572479 --width 768 --height 576 --focal 1815.841435 --cx 383.5 "
        "--cy 287.5 --camera-height 244.1370741 --pitch 0 --spacing 30.48385865 "
        "--prior-spacing 34.2438233 --calibration-x -20.00349786 --heading -7.083053194 "
        "--curvature 0 --drift 0.3810136441 --travel 2.9083314 --groove engraved --calibration-dark "
        "--wear 0.0005409022596 --rust 0.3252731223 --scratches 0.7416677204 --scratches-parallel 0.35 "
        "--glare 0.8409192356 --flame 0 --noise 2.134767502 --texture 0.863996253 "
        "--nicks 0.2059961034 --blur 0.9477997724 --plate-level 142.2132461 "
        "--calibration-width 0.3085289198 --calibration-contrast 28.33533726 "
        "--groove-width 0.3052804342 --groove-contrast 68.11707327 --bevel-width 9.678186849 "
        "--kerf 4.026436749 --bevel-contrast 35.05412351 --bevel-sign -1 --exposure 1.386266033 "
        "--vignetting 0 --grinding 0 --motion-blur 3.559225482 --lateral-osc 0 "
        "--lateral-osc-period 20 --lateral-osc-phase 0");
    const SweepDetection r = detect_sweep_scene(sc);  // the prior spacing: 34.2438233 mm
    std::printf("right on %d of 30 frames\n", r.right);
    EXPECT_GE(r.right, 24);  // 6 with the clipped rows in the templates
    EXPECT_EQ(r.wrong_asserted, 0);
}

// Two scribed lines 0.24 and 0.28 mm wide (contrast 23 and 50 grey, noise 5.9) across a
// plate with strong grinding streaks (0.84) that run at a slant (sweep sequence 250). On
// many frames the streaks take the 1/4-level vote of the shared terms, and no offset search
// under the streaks' slant finds the straight lines: detection alone was right on 20 of 30
// frames, wrong on the first five. Where neither line of the result is near sure, the
// shared terms are voted again on the 1/2-level edges and searched again
// (GrooveDetector::Impl::detect, kRevoteBelow; docs/algorithm.md section 4): right on 26,
// none asserted wrong.
TEST(GrooveDetector, AStreakFieldThatTakesTheQuarterLevelVoteIsVotedAgainAtHalf) {
    // Sweep sequence 250 (seed 1): its `synth` options from `seamtrack sweep --per-sequence`.
    const SweepScene sc = sweep_scene(
        "--seed 11201552595257910402 --width 640 --height 480 --focal 1779.405528 --cx 319.5 "
        "--cy 239.5 --camera-height 267.1343692 --pitch 0 --spacing 32.91042789 "
        "--prior-spacing 32.01033869 --calibration-x -17.99492365 --heading 0 --curvature 0 "
        "--drift -0.007903520969 --travel 3.861342258 --groove engraved --wear 0.1201624133 "
        "--rust 0.5397791505 --scratches 0.5828347919 --scratches-parallel 0.35 --glare 0.1425280227 "
        "--flame 0 --noise 5.860034084 --texture 0.6238691108 --nicks 0.07124768522 "
        "--blur 0.9461893886 --plate-level 129.9683743 --calibration-width 0.24161829 "
        "--calibration-contrast 23.28618139 --groove-width 0.2835116289 --groove-contrast 49.80953059 "
        "--bevel-width 7.199300283 --kerf 3.13057834 --bevel-contrast 31.18697957 --bevel-sign 1 "
        "--exposure 1.075324992 --vignetting 0 --grinding 0.8380941786 --motion-blur 0.5604081474 "
        "--lateral-osc 0 --lateral-osc-period 20 --lateral-osc-phase 0");
    const SweepDetection r = detect_sweep_scene(sc);  // the prior spacing: 32.01033869 mm
    std::printf("right on %d of 30 frames, %d of the first five\n", r.right, r.first_five);
    EXPECT_GE(r.right, 24);      // 20 with the 1/4-level vote alone
    EXPECT_GE(r.first_five, 2);  // 0 with it
    EXPECT_EQ(r.wrong_asserted, 0);
}

// A dark calibration line 1.45 mm (17 px) wide under a glare that clips the plate white
// around it on most of its rows (62% on average; over half on 24 of 30 frames), at gain 1.8 with grinding streaks, 1280x1024 (sweep
// sequence 46 of seed 2, a seed the engine was not tuned on). The coarse levels sit on one
// edge of so wide a line, and the ridge centring (SubpixelFitter::ridge_centre) moves it onto
// the centre from the line-aligned median of the rows: the clipped rows, flat, made that
// median flat, and the line stayed on its edge, 9 px off, on 28 of 30 frames. Where every
// row's median shows no pair of edges, the ridge is now looked for again without the rows
// clipped white across its whole span.
TEST(GrooveDetector, AWideLineSeenOnlyBetweenGlaresIsCentred) {
    // Sweep sequence 46 (seed 2): its `synth` options from `seamtrack sweep --per-sequence`.
    const SweepScene sc = sweep_scene(
        "--seed 13808437454230283989 --width 1280 --height 1024 --focal 3348.065459 --cx 639.5 --cy "
        "511.5 --camera-height 249.3274265 --pitch 17.99627874 --spacing 34.15051742 --prior-spacing "
        "35.36567398 --calibration-x -18.42806376 --heading 0 --curvature 0 --drift -0.04717317567 "
        "--travel 2.17998241 --groove bevel --calibration-dark --wear 0.3794010051 --rust "
        "0.3139100965 --scratches 0.9255853099 --scratches-parallel 0.35 --glare 0.6744179545 --flame "
        "0 --noise 4.537237938 --texture 0.8428128602 --nicks 0.08705272089 --blur 0.9313068975 "
        "--plate-level 132.1939414 --calibration-width 1.453726611 --calibration-contrast 35.11956093 "
        "--groove-width 0.6075745917 --groove-contrast 64.89439433 --bevel-width 3.245418505 --kerf "
        "4.884158937 --bevel-contrast 38.07598132 --bevel-sign -1 --exposure 1.8 --vignetting "
        "0.7019546507 --grinding 0.9686614622 --motion-blur 0 --lateral-osc 0 --lateral-osc-period 20 "
        "--lateral-osc-phase 0");
    SceneGenerator gen(sc.spec, sc.seed);
    GrooveDetector det(sc.detector);
    const double tol = 2.0 * sc.spec.camera.width / 768.0;  // score.py's, at 1280 px
    int right = 0, wrong_asserted = 0, mostly_clipped = 0;
    for (int n = 0; n < 30; ++n) {
        const SceneFrame f = gen.render(n);
        // As the sweep's washed-out bucket measures it (rows clipped white within 4 px).
        mostly_clipped += washed_out_share(f, kCalibration) > 0.5;
        const Measurement m = det.detect(f.image, static_cast<std::uint64_t>(n));
        const bool ok = m.found && both_right(m.model, f, tol);
        right += ok;
        wrong_asserted += !ok && m.found && pair_asserted(m);
    }
    std::printf("right on %d of 30 frames; the calibration line clipped on most rows on %d\n", right, mostly_clipped);
    ASSERT_GE(mostly_clipped, 20) << "precondition: the line clipped white on most of its rows";
    EXPECT_GE(right, 15);
    EXPECT_EQ(wrong_asserted, 0);
}

// Two pairs, each with one line sure (sweep sequence 53 of seed 2, a seed the engine was not
// tuned on: an over-exposed plate, gain 1.8, glare 0.87, vignetting 0.85). The right pair's
// calibration line stands in the glare, seen on a fifth of its rows at 2-4 times the noise;
// the pair shifted by one line puts its groove one spacing right of the real one, where the
// plate shows nothing (its inlier rows at a fifth to a third of the noise). The withheld
// model weighs coverage and hardly the contrast, so both weaker lines stood at 0.22-0.46 and
// verify_hypotheses took the shifted pair on 10 of 30 frames. Within
// DetectorConfig::withheld_tie the pair whose weaker line the gate sees better now wins:
// detection right on 22 of 30 frames, 20 with the tie-break off. The test runs both.
TEST(GrooveDetector, OfTwoUnsurePairsTheOneWhoseWeakerLineIsSeenWins) {
    SweepScene sc = sweep_scene(seamtrack::test::kSeed2Sequence53);  // tests/support/sweep_scenes.hpp
    const SweepDetection with_tie = detect_sweep_scene(sc);
    sc.detector.withheld_tie = 0;
    const SweepDetection without = detect_sweep_scene(sc);
    std::printf("right on %d of 30 frames (without the tie-break: %d)\n", with_tie.right, without.right);
    EXPECT_GE(with_tie.right, 22);
    EXPECT_LE(without.right, with_tie.right - 2) << "the case did not occur: the tie-break decides nothing here";
    EXPECT_EQ(with_tie.wrong_asserted, 0);
}

// A bevel's far edge taken for the groove, with its facing edge barely seen (sweep sequence 23
// of seed 3, a seed the engine was not tuned on): a 6.2 mm bright bevel and a 3.9 mm kerf on an
// over-exposed plate, the groove's 9 px at its truth clipped white on most rows
// (vision::washed_out_share). Across the line-aligned median the facing edge, plate to bevel,
// stands at a tenth of the far edge, bevel to kerf: too weak for the groove to move to (under
// 0.15 of the strongest edge), well above the profile's ripple. On 6 of 30 frames
// detection placed the groove on the far edge, 48 px right, and asserted it at 0.87-0.99.
// Such an edge now makes the groove as ambiguous as a rival as strong as itself
// (DetectorConfig::weak_facing_edge): none asserted wrong, and the frames right unchanged.
// The test runs both.
TEST(GrooveDetector, ABevelsFarEdgeBesideABarelySeenFacingEdgeIsNotAsserted) {
    SweepScene sc = sweep_scene(seamtrack::test::kSeed3Sequence23);  // tests/support/sweep_scenes.hpp
    int washed = 0;
    {
        SceneGenerator gen(sc.spec, sc.seed);
        for (int n = 0; n < 30; n += 5) washed += washed_out_share(gen.render(n), kGroove) > 0.5;
    }
    const SweepDetection with_rule = detect_sweep_scene(sc);
    sc.detector.weak_facing_edge = false;
    const SweepDetection without = detect_sweep_scene(sc);
    std::printf("right on %d of 30 frames, %d asserted wrong (without the rule: %d right, %d asserted wrong)\n",
                with_rule.right, with_rule.wrong_asserted, without.right, without.wrong_asserted);
    ASSERT_GE(washed, 4) << "precondition: the groove clipped white on most of its rows";
    EXPECT_EQ(with_rule.wrong_asserted, 0);
    EXPECT_GE(with_rule.right, without.right - 1);
    EXPECT_GE(without.wrong_asserted, 3) << "the case did not occur: the rule decides nothing here";
}

// Seed 2's sweep sequence 251 (tests/support/sweep_scenes.hpp): the search places the groove
// on its bevel's facing edge, 14% beyond the prior spacing, and the 1/4-level groove-complex
// step moves it left onto a grinding streak that the prior likes better. The pair as the
// search placed it is verified too (DetectorConfig::verify_unmoved_below_support).
TEST(GrooveDetector, AStreakInFrontOfABevelIsNotTakenForItsFacingEdge) {
    const SweepScene sc = sweep_scene(seamtrack::test::kSeed2Sequence251);
    ASSERT_GE(sc.spec.grinding, 0.5) << "precondition: grinding streaks beside the lines";
    ASSERT_GE(sc.spec.bevel_width_mm, 10.0) << "precondition: a wide bevel band";
    DetectorConfig off = sc.detector;
    off.verify_unmoved_below_support = 0;
    const std::vector<SweepDetection> r = detect_sweep_scene(sc, {sc.detector, off});
    const SweepDetection& with_rule = r[0];
    const SweepDetection& without = r[1];
    std::printf("right on %d of 30 frames, %d asserted wrong (without the rule: %d right, %d asserted wrong)\n",
                with_rule.right, with_rule.wrong_asserted, without.right, without.wrong_asserted);
    EXPECT_GE(with_rule.right, 20);
    EXPECT_EQ(with_rule.wrong_asserted, 0);
    EXPECT_LE(without.right, 3) << "the case did not occur: the rule decides nothing here";
}
