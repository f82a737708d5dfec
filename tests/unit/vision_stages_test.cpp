// Sobel edges, the ARHT pair solution and vote, Tabu search and the MAP score.
#include <gtest/gtest.h>

#include <cmath>

#include <opencv2/imgproc.hpp>

#include "vision/internal/arht.hpp"
#include "vision/internal/edge_image.hpp"
#include "vision/internal/map_score.hpp"
#include "vision/internal/subpixel_fit.hpp"
#include "vision/internal/tabu_search.hpp"
#include "vision/random.hpp"

using namespace seamtrack::vision;

namespace {

CameraGeometry stage_camera(double pitch, int w = 640, int h = 480) {
    CameraGeometry g;
    g.focal_px = 1700.0 * w / 640; g.cx = (w - 1) / 2.0; g.cy = (h - 1) / 2.0; g.height_mm = 260;
    g.pitch_deg = pitch; g.width = w; g.height = h;
    return g;
}

// Anti-aliased dark lines of width `wpx` following the model, on a mid-grey plate.
cv::Mat render(const LinePairModel& m, int w, int h, double wpx = 4, double noise = 0, std::uint64_t seed = 1) {
    cv::Mat img(h, w, CV_8UC1);
    Rng rng(seed);
    for (int y = 0; y < h; ++y) {
        const double x0 = m.x(0, y), x1 = m.x(1, y);
        for (int x = 0; x < w; ++x) {
            double v = 140;
            for (double xl : {x0, x1}) {
                const double d = std::abs(x - xl) - wpx / 2;
                v -= 60 * std::clamp(0.5 - d, 0.0, 1.0);
            }
            if (noise > 0) v += noise * (rng.uniform() + rng.uniform() + rng.uniform() - 1.5) * 2;
            img.at<std::uint8_t>(y, x) = cv::saturate_cast<std::uint8_t>(v);
        }
    }
    return img;
}

}  // namespace

TEST(EdgeImage, VerticalStepGivesItsEdgeAndDirection) {
    cv::Mat img(40, 50, CV_8UC1, cv::Scalar(50));
    img.colRange(25, 50).setTo(150);
    EdgeImage e;
    e.compute(img, 1.0, EdgeOptions{});
    ASSERT_FALSE(e.pixels().empty());
    for (const EdgePixel& p : e.pixels()) {
        EXPECT_TRUE(p.x == 24.0f || p.x == 25.0f) << p.x;
        EXPECT_NEAR(EdgeImage::direction(p), 0.0, 1e-6);  // eq 5: gradient points to the bright side
        EXPECT_NEAR(p.amp, 100.0, 1e-3);                  // eq 4 with the /4 scaling: the step height
    }
    // One pixel per row after non-maximum suppression (rows 1..38).
    EXPECT_EQ(e.pixels().size(), 38u);
}

TEST(EdgeImage, CoordinatesMapBackToFullResolution) {
    cv::Mat img(40, 48, CV_8UC1, cv::Scalar(50));
    img.colRange(24, 48).setTo(150);
    cv::Mat q;
    cv::resize(img, q, cv::Size(), 0.25, 0.25, cv::INTER_AREA);
    EdgeImage e;
    e.compute(q, 0.25, EdgeOptions{});
    ASSERT_FALSE(e.pixels().empty());
    for (const EdgePixel& p : e.pixels()) EXPECT_NEAR(p.x, 23.5, 2.5);
}

TEST(EdgeImage, BlankAndOddSizedFramesAreFine) {
    for (cv::Size s : {cv::Size(17, 13), cv::Size(1280, 1024), cv::Size(3, 3)}) {
        cv::Mat img(s, CV_8UC1, cv::Scalar(0));
        EdgeImage e;
        e.compute(img, 1.0, EdgeOptions{});
        EXPECT_TRUE(e.pixels().empty());
        EXPECT_EQ(e.row_start().size(), static_cast<size_t>(s.height) + 1);
    }
}

TEST(Arht, PairSolutionIsExactOnTheModel) {
    for (double pitch : {0.0, 12.0}) {
        LinePairModel m = LinePairModel::for_geometry(stage_camera(pitch), 239.5);
        m.a = {210, 440};
        m.b = 0.07;
        m.k = 4e-5;
        // Pixels from the same line and from different lines: the identity does not involve S.
        for (auto [l1, l2] : {std::pair{0, 0}, std::pair{0, 1}, std::pair{1, 1}}) {
            double b, k;
            ASSERT_TRUE(arht_pair_solution(m, m.x(l1, 30), 30, m.slope(l1, 30), m.x(l2, 410), 410, m.slope(l2, 410), b, k));
            EXPECT_NEAR(b, m.b, 1e-9);
            EXPECT_NEAR(k, m.k, 1e-12);
        }
    }
}

TEST(Arht, RecoversSharedTermsOfARenderedPair) {
    for (double pitch : {0.0, 12.0}) {
        const CameraGeometry g = stage_camera(pitch);
        LinePairModel truth = LinePairModel::for_geometry(g, 239.5);
        truth.a = {220, 450};
        truth.b = -0.08;
        truth.k = 6e-5;  // 3.5 px of bend at the image edge
        const cv::Mat img = render(truth, 640, 480, 4, 6);
        cv::Mat q;
        cv::resize(img, q, cv::Size(), 0.25, 0.25, cv::INTER_AREA);
        EdgeImage e;
        EdgeOptions eo;
        eo.ksize = 5;
        e.compute(q, 0.25, eo);
        Rng rng(7);
        Arht arht;
        const ArhtResult r = arht.run(e.pixels(), LinePairModel::for_geometry(g, 239.5), 480, q.rows, rng, ArhtOptions{});
        ASSERT_TRUE(r.ok);
        // Coarse level: within a few px at the image edge (the finer levels refine).
        EXPECT_NEAR(r.b * 240, truth.b * 240, 6.0) << "pitch " << pitch;
        EXPECT_NEAR(r.k * 240 * 240, truth.k * 240 * 240, 6.0);
        EXPECT_GT(r.votes_in_circle, 10);
    }
}

TEST(Arht, NoEdgesNoAnswer) {
    Rng rng(1);
    Arht arht;
    std::vector<EdgePixel> none;
    EXPECT_FALSE(arht.run(none, LinePairModel{}, 480, 120, rng, ArhtOptions{}).ok);
}

TEST(TabuSearch, FindsTheGlobalOptimumOfAKnownObjective) {
    // Two peaks: a broad local one at (-5, 3), where the search starts, and the
    // higher global one at (9.7, -4.2) across a valley.
    auto f = [](const std::array<double, 2>& p) {
        const double a = std::exp(-((p[0] + 5) * (p[0] + 5) + (p[1] - 3) * (p[1] - 3)) / 50.0);
        const double b = 1.5 * std::exp(-((p[0] - 9.7) * (p[0] - 9.7) + (p[1] + 4.2) * (p[1] + 4.2)) / 20.0);
        return a + b;
    };
    std::vector<std::array<double, 2>> scratch;
    TabuOptions opt;
    opt.step0 = 20;
    opt.neighbours = 24;
    opt.tabu_radius = 2;
    opt.max_iterations = 200;
    opt.min_step = 0.01;
    int found = 0;
    for (std::uint64_t seed = 1; seed <= 20; ++seed) {
        Rng rng(seed);
        const TabuResult r = tabu_maximize(f, {-5, 3}, {-40, -40}, {40, 40}, opt, rng, scratch);
        if (std::abs(r.best[0] - 9.7) < 0.1 && std::abs(r.best[1] + 4.2) < 0.1) ++found;
        EXPECT_LE(r.iterations, opt.max_iterations);
    }
    EXPECT_GE(found, 17);  // leaves the local maximum it started on nearly always
}

TEST(TabuSearch, DeterministicForASeed) {
    auto f = [](const std::array<double, 2>& p) { return -(p[0] - 1) * (p[0] - 1) - (p[1] - 2) * (p[1] - 2); };
    std::vector<std::array<double, 2>> scratch;
    Rng r1(42), r2(42);
    const TabuResult a = tabu_maximize(f, {0, 0}, {-5, -5}, {5, 5}, TabuOptions{}, r1, scratch);
    const TabuResult b = tabu_maximize(f, {0, 0}, {-5, -5}, {5, 5}, TabuOptions{}, r2, scratch);
    EXPECT_EQ(a.best, b.best);
    EXPECT_EQ(a.evaluations, b.evaluations);
    EXPECT_NEAR(a.best[0], 1, 0.3);
    EXPECT_NEAR(a.best[1], 2, 0.3);
}

TEST(MapScore, SpacingPriorIsEq10) {
    EXPECT_DOUBLE_EQ(spacing_log_prior(100, 330, 230, 20), 0.0);
    EXPECT_DOUBLE_EQ(spacing_log_prior(100, 350, 230, 20), -1.0);  // exp(-(20/20)^2)
}

TEST(MapScore, ProfileEqualsThePerPixelLikelihood) {
    const CameraGeometry g = stage_camera(12);
    LinePairModel m = LinePairModel::for_geometry(g, 239.5);
    m.a = {220, 450};
    m.b = 0.03;
    m.k = 2e-5;
    const cv::Mat img = render(m, 640, 480, 4, 4);
    cv::Mat h;
    cv::resize(img, h, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
    EdgeImage e;
    e.compute(h, 0.5, EdgeOptions{});
    OffsetProfile prof;
    prof.build(e, m, 150, 520, 3.0, 1e9f);
    double best_a = 0, best_v = -1;
    for (double a = 150; a < 520; a += 0.5)
        if (prof.at(a) > best_v) { best_v = prof.at(a); best_a = a; }
    EXPECT_TRUE(std::abs(best_a - 220) < 2.5 || std::abs(best_a - 450) < 2.5) << best_a;
    // At bin centres, the profile is the same sum as eq 11 evaluated pixel by pixel
    // (up to the small slope change of pixels off the line, which the direct sum also ignores).
    for (double a : {220.0 - prof.a_min() + prof.a_min(), 450.0, 300.0}) {
        LinePairModel t = m;
        t.a[1] = a;
        const double direct = line_likelihood(e, t, 1, 3.0, 1e9f);
        const double binned = prof.at(a);
        EXPECT_NEAR(binned, direct, 0.05 * std::max(1.0, direct)) << a;
    }
    // No evidence between the lines.
    EXPECT_LT(prof.at(335), 0.05 * best_v);
}

// A pair whose groove lies left of its calibration line (lines crossed, or a wild coarse
// hypothesis) asks for a profile of negative width: no result, and no exception. (The sweep
// found std::length_error thrown from here on a dim, motion-blurred frame.)
TEST(SubpixelFitter, DegenerateProfileWindowsAreRefusedNotThrown) {
    cv::Mat img(480, 640, CV_8UC1, cv::Scalar(60));
    img.colRange(300, 304).setTo(20);
    LinePairModel m;
    m.y0 = 239.5;
    m.xc = 319.5;
    m.a = {400, 302};
    SubpixelFitter f;
    double shift = 1;
    EXPECT_NO_THROW(shift = f.groove_facing_edge(img, m, -40, 5, 5, 2));
    EXPECT_EQ(shift, 0.0);
    EXPECT_NO_THROW(shift = f.groove_facing_edge(img, m, -3, 1, 1, 2));
    EXPECT_EQ(shift, 0.0);
}

// An engraved groove 12 px wide (edges at 394 and 406) with the model 4 px left of its
// centre: the template, 10 px either side of the model, ends before the groove's right edge
// and shows one edge, which the fit took for a step (the groove placed on its left edge,
// 6 px off). A lone edge is looked at again over the profiles' whole span (the template
// and the per-row search, 13 px either side): the right edge lies there, and the groove is
// the ridge between the two (sweep sequence 91 of seed 1, where the step was asserted).
// With the second look off, the step: the test runs both.
TEST(SubpixelFitter, AWideGroovesFarEdgeBeyondTheTemplateMakesItARidge) {
    cv::Mat img(480, 640, CV_8UC1, cv::Scalar(150));
    img.colRange(249, 252).setTo(90);  // calibration line, 3 px
    img.colRange(394, 406).setTo(80);  // groove, 12 px: centre 399.5
    for (bool second_look : {true, false}) {
        LinePairModel m;
        m.y0 = 239.5;
        m.xc = 319.5;
        m.a = {250, 395.5};
        SubpixelFitter f;
        SubpixelOptions so;
        so.half_window = 10;
        so.max_shift = 3;
        so.max_line_px = 15;
        so.wide_second_look = second_look;
        std::array<LineEvidence, 2> ev;
        ASSERT_TRUE(f.refine(img, m, so, ev));
        if (second_look) {
            EXPECT_EQ(ev[1].shape, LineShape::kRidge);
            EXPECT_NEAR(ev[1].half_width, 6.0, 0.6);
            EXPECT_NEAR(m.x(1, 239.5), 399.5, 0.5);
        } else {
            EXPECT_EQ(ev[1].shape, LineShape::kStep) << "the case did not occur: the template saw both edges";
            EXPECT_GT(std::abs(m.x(1, 239.5) - 399.5), 4.0);
        }
        EXPECT_NEAR(m.x(0, 239.5), 250.0, 0.5);
    }
}

// A glare that clips plate and lines white on 340 of the 480 rows: the 140 rows left show
// both lines plainly. The clipped rows flattened each line's median template, and the fit
// was refused (no template, no rows matched). Rows clipped white across the whole span are
// now left out of the template when they are a quarter of the rows or more, and every row
// left is matched at its own row (a row index that ran over the skipped rows put the bottom
// rows' positions on the rows below the top ones, and bent the fit).
TEST(SubpixelFitter, RowsClippedWhiteAcrossTheLineAreLeftOutOfItsTemplate) {
    LinePairModel truth;
    truth.y0 = 239.5;
    truth.xc = 319.5;
    truth.a = {250, 400};
    truth.b = 0.08;
    cv::Mat img = render(truth, 640, 480, 3, 2.0);
    img.rowRange(60, 400).setTo(255);
    LinePairModel m = truth;
    m.a = {251.5, 398.8};
    m.b = 0.075;
    SubpixelFitter f;
    SubpixelOptions so;
    std::array<LineEvidence, 2> ev;
    ASSERT_TRUE(f.refine(img, m, so, ev));
    for (int line = 0; line < 2; ++line) {
        EXPECT_EQ(ev[line].rows_in_view, 480) << "line " << line;
        EXPECT_GT(ev[line].rows_matched, 120) << "line " << line;
        EXPECT_LE(ev[line].rows_matched, 140) << "line " << line;  // none of the clipped rows
        for (double y : {10.0, 239.5, 470.0}) EXPECT_NEAR(m.x(line, y), truth.x(line, y), 0.3) << line << " @" << y;
    }
}
