#include "sim/scene_generator.hpp"

#include <cmath>
#include <numbers>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "tests/support/vision_scenes.hpp"

namespace seamtrack::vision {
namespace {

using test::centred_camera;
using test::remove_distractors;

// No distractors, no noise, known plate level: what is left is the lines.
SceneSpec clean_spec(int w, int h, double pitch_deg = 0.0) {
    SceneSpec s;
    s.camera = centred_camera(w, h, pitch_deg);
    remove_distractors(s);
    s.noise_sigma = 0;
    s.texture = 0;
    s.plate_level = 120;
    return s;
}

// Both lines' truth rows against model m (within 1e-6 px); `checked` counts the rows in view.
void expect_truth_on_model(const SceneFrame& f, const LinePairModel& m, int height, const std::string& what,
                           int& checked) {
    checked = 0;
    for (int i = 0; i < 2; ++i)
        for (int y = 0; y < height; ++y) {
            if (std::isnan(f.truth_x[i][y])) continue;
            ASSERT_NEAR(f.truth_x[i][y], m.x(i, y), 1e-6) << what << "line " << i << " row " << y;
            ++checked;
        }
}

bool identical(const cv::Mat& a, const cv::Mat& b) {
    return a.size() == b.size() && a.type() == b.type() && cv::norm(a, b, cv::NORM_INF) == 0;
}

TEST(SceneGenerator, DeterministicPerSeedAndFrame) {
    SceneSpec s;
    s.camera = centred_camera(320, 240);
    s.flame = 0.5;
    const SceneFrame a = SceneGenerator(s, 7).render(3);
    const SceneFrame b = SceneGenerator(s, 7).render(3);
    EXPECT_TRUE(identical(a.image, b.image));
    for (int i = 0; i < 2; ++i)
        for (std::size_t y = 0; y < a.truth_x[i].size(); ++y) {
            const double u = a.truth_x[i][y], v = b.truth_x[i][y];
            EXPECT_TRUE((std::isnan(u) && std::isnan(v)) || u == v);
        }
    EXPECT_EQ(a.visible_fraction, b.visible_fraction);
    EXPECT_FALSE(identical(a.image, SceneGenerator(s, 8).render(3).image));
    EXPECT_FALSE(identical(a.image, SceneGenerator(s, 7).render(4).image));
}

TEST(SceneGenerator, SizesHonoured) {
    for (auto [w, h] : {std::pair{640, 480}, {1280, 1024}, {97, 61}, {16, 16}, {61, 97}}) {
        for (double pitch : {0.0, 12.0}) {
            SceneSpec s;
            s.camera = centred_camera(w, h, pitch);
            s.groove = GrooveStyle::kBevel;
            const SceneFrame f = SceneGenerator(s, 1).render(2);
            EXPECT_EQ(f.image.cols, w);
            EXPECT_EQ(f.image.rows, h);
            EXPECT_EQ(f.image.type(), CV_8UC1);
            for (int i = 0; i < 2; ++i) {
                EXPECT_EQ(f.truth_x[i].size(), static_cast<std::size_t>(h));
                EXPECT_EQ(f.visible_rows[i].size(), static_cast<std::size_t>(h));
            }
        }
    }
}

TEST(SceneGenerator, StraightDownTruthIsConstantColumn) {
    SceneSpec s;
    s.camera = centred_camera(640, 480);
    s.drift_mm_per_frame = 0;
    const CameraGeometry& g = s.camera;
    for (std::uint64_t n : {0u, 5u}) {
        const SceneFrame f = SceneGenerator(s, 3).render(n);
        const std::array<double, 2> X{s.calibration_x_mm, s.calibration_x_mm + s.line_spacing_mm};
        for (int i = 0; i < 2; ++i) {
            const double expect = g.cx + X[i] * g.focal_px / g.height_mm;
            for (int y = 0; y < g.height; ++y) ASSERT_NEAR(f.truth_x[i][y], expect, 1e-9) << "line " << i << " row " << y;
        }
    }
}

// Straight path seen by a pitched camera: eq 1 with c = 0, both lines straight
// in the image and meeting at the horizon row:
//   S_i = X_i sin p / H - tan h cos p,   td = cx + f tan h / sin p.
TEST(SceneGenerator, PitchedStraightTruthMatchesEq1) {
    for (double pitch : {15.0, -10.0}) {
        SceneSpec s;
        s.camera = centred_camera(640, 480, pitch);
        s.heading_deg = 2.0;
        s.drift_mm_per_frame = 0;
        const CameraGeometry& g = s.camera;
        const double p = g.pitch_rad(), th = std::tan(s.heading_deg * std::numbers::pi / 180.0);
        Eq1Params q;
        q.hz = g.horizon_row();
        q.c = 0;
        q.td = g.cx + g.focal_px * th / std::sin(p);
        for (int i = 0; i < 2; ++i)
            q.S[i] = (s.calibration_x_mm + i * s.line_spacing_mm) * std::sin(p) / g.height_mm - th * std::cos(p);
        const LinePairModel m = LinePairModel::from_eq1(q, g.height / 2.0, g.cx);
        const SceneFrame f = SceneGenerator(s, 4).render(0);
        int checked = 0;
        ASSERT_NO_FATAL_FAILURE(
            expect_truth_on_model(f, m, g.height, "pitch " + std::to_string(pitch) + " ", checked));
        EXPECT_GT(checked, g.height);  // both lines mostly in view
        // Exactly linear: second differences vanish.
        int linear = 0;
        for (int y = 1; y + 1 < g.height; ++y) {
            const auto& t = f.truth_x[kGroove];
            if (std::isnan(t[y - 1]) || std::isnan(t[y + 1])) continue;
            ASSERT_NEAR(t[y - 1] - 2 * t[y] + t[y + 1], 0.0, 1e-9);
            ++linear;
        }
        EXPECT_GT(linear, g.height / 2);
    }
}

// Curved path, pitched camera: eq 1 with c != 0, from the projection by hand:
//   c = kappa H f^2 / (2 sin^3 p),  S_i = X_i sin p / H - tan h cos p + kappa H cos^2 p / (2 sin p),
//   td = cx + f tan h / sin p - kappa H f cos p / sin^2 p.
TEST(SceneGenerator, PitchedCurvedTruthMatchesEq1) {
    SceneSpec s;
    s.camera = centred_camera(640, 480, 15.0);
    s.heading_deg = 1.5;
    s.curvature_per_m = 2.0;
    const CameraGeometry& g = s.camera;
    const double p = g.pitch_rad(), th = std::tan(s.heading_deg * std::numbers::pi / 180.0);
    const double kap = s.curvature_per_m / 1000.0, sp = std::sin(p), cp = std::cos(p);
    Eq1Params q;
    q.hz = g.horizon_row();
    q.c = 0.5 * kap * g.height_mm * g.focal_px * g.focal_px / (sp * sp * sp);
    q.td = g.cx + g.focal_px * th / sp - kap * g.height_mm * g.focal_px * cp / (sp * sp);
    for (int i = 0; i < 2; ++i)
        q.S[i] = (s.calibration_x_mm + i * s.line_spacing_mm) * sp / g.height_mm - th * cp +
                 0.5 * kap * g.height_mm * cp * cp / sp;
    const LinePairModel m = LinePairModel::from_eq1(q, g.height / 2.0, g.cx);
    const SceneFrame f = SceneGenerator(s, 4).render(0);
    int checked = 0;
    ASSERT_NO_FATAL_FAILURE(expect_truth_on_model(f, m, g.height, "", checked));
    EXPECT_GT(checked, g.height);  // both lines mostly in view
}

// The frame's truth_model reproduces truth_x for curved, drifting, travelling paths.
TEST(SceneGenerator, TruthModelMatchesTruthRows) {
    for (double pitch : {0.0, 1e-4, 20.0, -8.0}) {
        SceneSpec s;
        s.camera = centred_camera(800, 600, pitch);
        s.heading_deg = -3.0;
        s.curvature_per_m = 1.5;
        s.drift_mm_per_frame = 0.2;
        for (std::uint64_t n : {0u, 7u}) {
            const SceneFrame f = SceneGenerator(s, 5).render(n);
            EXPECT_DOUBLE_EQ(f.truth_model.y0, 300.0);
            int checked = 0;
            ASSERT_NO_FATAL_FAILURE(expect_truth_on_model(
                f, f.truth_model, s.camera.height,
                "pitch " + std::to_string(pitch) + " n " + std::to_string(n) + " ", checked));
            EXPECT_GT(checked, s.camera.height) << "pitch " << pitch << " n " << n;  // both lines mostly in view
        }
    }
}

// Sub-pixel: the rendered line is where the truth says it is.
// Calibration: centroid of the contrast profile; engraved groove: centroid;
// bevel groove: the 50 % crossing of the step from plate to bevel.
TEST(SceneGenerator, RenderedLinesSitOnTruth) {
    for (double pitch : {0.0, 12.0}) {
        for (GrooveStyle style : {GrooveStyle::kEngraved, GrooveStyle::kBevel}) {
            for (bool bright : {true, false}) {
                SceneSpec s = clean_spec(640, 480, pitch);
                s.heading_deg = 4.0;
                s.curvature_per_m = 1.0;
                s.groove = style;
                s.calibration_bright = bright;
                const SceneFrame f = SceneGenerator(s, 11).render(3);
                for (int y : {20, 120, 240, 360, 460}) {
                    const auto* row = f.image.ptr<std::uint8_t>(y);
                    for (int i = 0; i < 2; ++i) {
                        const double xt = f.truth_x[i][y];
                        ASSERT_FALSE(std::isnan(xt));
                        const int xr = static_cast<int>(std::lround(xt));
                        ASSERT_TRUE(xr >= 10 && xr < 630);
                        if (i == kCalibration || style == GrooveStyle::kEngraved) {
                            double sw = 0, swx = 0;
                            for (int x = xr - 8; x <= xr + 8; ++x) {
                                const double w = std::abs(row[x] - 120.0);
                                sw += w, swx += w * x;
                            }
                            ASSERT_GT(sw, 20.0);
                            EXPECT_NEAR(swx / sw, xt, 0.2) << "line " << i << " row " << y << " pitch " << pitch;
                        } else {
                            // Bevel level at the edge, extrapolated from just inside the band.
                            const double l2 = row[xr + 3], l5 = row[xr + 6];
                            const double edge_level = l2 - (l5 - l2) * (xr + 3 - xt) / 3.0;
                            const double mid = 0.5 * (120.0 + edge_level);
                            double cross = std::nan("");
                            for (int x = xr - 4; x < xr + 3; ++x) {
                                const double a = row[x] - mid, b = row[x + 1] - mid;
                                if ((a <= 0 && b > 0) || (a >= 0 && b < 0)) {
                                    cross = x + a / (a - b);
                                    break;
                                }
                            }
                            ASSERT_FALSE(std::isnan(cross)) << "row " << y;
                            EXPECT_NEAR(cross, xt, 0.2) << "bevel edge row " << y << " pitch " << pitch;
                        }
                    }
                }
            }
        }
    }
}

// Groove left of the calibration line: the bevel band turns round with it.
TEST(SceneGenerator, BevelFacesTheCalibrationLine) {
    SceneSpec s = clean_spec(640, 480);
    s.groove = GrooveStyle::kBevel;
    s.calibration_x_mm = 17.0;
    s.line_spacing_mm = -35.0;
    const SceneFrame f = SceneGenerator(s, 12).render(0);
    for (int y : {50, 240, 430}) {
        const int xt = static_cast<int>(std::lround(f.truth_x[kGroove][y]));
        const auto* row = f.image.ptr<std::uint8_t>(y);
        EXPECT_EQ(row[xt + 3], 120) << "plate side";
        EXPECT_GT(std::abs(row[xt - 3] - 120), 10) << "bevel side";
    }
}

TEST(SceneGenerator, NegativeFramesHaveNoTruthAndNoLines) {
    SceneSpec s = clean_spec(320, 240);
    s.lines_visible = false;
    const SceneFrame f = SceneGenerator(s, 2).render(1);
    for (int i = 0; i < 2; ++i) {
        for (double x : f.truth_x[i]) EXPECT_TRUE(std::isnan(x));
        EXPECT_EQ(f.visible_fraction[i], 0.0);
    }
    // Clean plate without lines: flat.
    double mn = 0, mx = 0;
    cv::minMaxLoc(f.image, &mn, &mx);
    EXPECT_EQ(mn, 120.0);
    EXPECT_EQ(mx, 120.0);
}

TEST(SceneGenerator, FlameReducesGrooveVisibility) {
    for (std::uint64_t seed : {1u, 2u, 3u}) {
        SceneSpec s;
        s.camera = centred_camera(640, 480);
        s.glare = 0;
        s.flame = 0;
        const SceneFrame calm = SceneGenerator(s, seed).render(4);
        s.flame = 1.0;
        const SceneFrame hot = SceneGenerator(s, seed).render(4);
        EXPECT_GT(calm.visible_fraction[kGroove], 0.99);
        EXPECT_LT(hot.visible_fraction[kGroove], calm.visible_fraction[kGroove] - 0.05) << "seed " << seed;
        // The flame sits at the bottom: rows near the top stay visible.
        EXPECT_EQ(hot.visible_rows[kGroove][5], 1);
    }
}

TEST(SceneGenerator, WearReducesCalibrationVisibility) {
    SceneSpec s = clean_spec(640, 480);
    s.calibration_wear = 0;
    EXPECT_DOUBLE_EQ(SceneGenerator(s, 9).render(0).visible_fraction[kCalibration], 1.0);
    s.calibration_wear = 0.6;
    double sum = 0;
    for (std::uint64_t n = 0; n < 10; ++n) sum += SceneGenerator(s, 9).render(n * 40).visible_fraction[kCalibration];
    EXPECT_LT(sum / 10, 0.85);
    EXPECT_GT(sum / 10, 0.1);
}

// Plate-bound content (texture, rust, nicks, scratches, wear) moves with the
// plate: with travel of exactly 8 px per frame the next frame is the previous
// one shifted down by 8 rows.
TEST(SceneGenerator, PlateContentMovesWithTravel) {
    SceneSpec s;
    s.camera = centred_camera(320, 240);
    s.glare = 0;
    s.flame = 0;
    s.noise_sigma = 0;
    s.rust = 0.8;
    s.scratches = 1.0;
    s.nicks = 1.0;
    s.calibration_wear = 0.5;
    s.drift_mm_per_frame = 0;
    s.travel_mm_per_frame = 8 * s.camera.mm_per_px(0);
    const SceneGenerator gen(s, 21);
    const SceneFrame a = gen.render(10), b = gen.render(11);
    const cv::Rect ra(0, 4, 320, 220), rb(0, 12, 320, 220);  // away from the blur's borders
    cv::Mat diff;
    cv::absdiff(a.image(ra), b.image(rb), diff);
    EXPECT_LE(cv::norm(diff, cv::NORM_INF), 2.0);
    EXPECT_LT(cv::mean(diff)[0], 0.05);
    for (int y = 0; y + 8 < 240; ++y) EXPECT_EQ(a.visible_rows[kCalibration][y], b.visible_rows[kCalibration][y + 8]);
}

TEST(SceneGenerator, ExtremeSettingsStaySane) {
    for (double pitch : {0.0, 25.0, -25.0}) {
        SceneSpec s;
        s.camera = centred_camera(257, 193, pitch);
        s.rust = 1;
        s.scratches = 1;
        s.nicks = 1;
        s.glare = 1;
        s.flame = 1;
        s.calibration_wear = 1;
        s.noise_sigma = 25;
        s.heading_deg = 20;
        s.curvature_per_m = 5;
        s.groove = GrooveStyle::kBevel;
        const SceneFrame f = SceneGenerator(s, 13).render(1000);
        ASSERT_EQ(f.image.type(), CV_8UC1);
        double mx = 0;
        cv::minMaxLoc(f.image, nullptr, &mx);
        EXPECT_EQ(mx, 255.0);  // flame saturates
        for (int i = 0; i < 2; ++i) {
            for (double x : f.truth_x[i]) EXPECT_TRUE(std::isnan(x) || (x >= -0.5 && x <= 256.5));
            EXPECT_GE(f.visible_fraction[i], 0.0);
            EXPECT_LE(f.visible_fraction[i], 1.0);
        }
    }
}

// The issue-11 knobs at their defaults are today's render; set explicitly to
// the defaults they must not change a pixel either.
TEST(SceneGenerator, NewKnobsAtDefaultsChangeNothing) {
    SceneSpec s;
    s.camera = centred_camera(320, 240, 8);
    s.flame = 0.5;
    SceneSpec t = s;
    t.exposure_gain = 1.0;
    t.vignetting = 0.0;
    t.grinding = 0.0;
    t.scratches_parallel = 0.35;
    t.motion_blur_px = 0.0;
    t.lateral_osc_mm = 0.0;
    t.lateral_osc_period_frames = 7;
    t.lateral_osc_phase_deg = 30;
    EXPECT_TRUE(identical(SceneGenerator(s, 4).render(5).image, SceneGenerator(t, 4).render(5).image));
    t.motion_blur_px = 0.9;  // a box shorter than a pixel is the identity
    EXPECT_TRUE(identical(SceneGenerator(s, 4).render(5).image, SceneGenerator(t, 4).render(5).image));
}

TEST(SceneGenerator, ExposureGainScalesRadianceAndSaturates) {
    SceneSpec s = clean_spec(320, 240);
    s.texture = 1;
    const SceneFrame ref = SceneGenerator(s, 3).render(0);
    s.exposure_gain = 0.3;
    const SceneFrame dark = SceneGenerator(s, 3).render(0);
    cv::Mat expect, diff;
    ref.image.convertTo(expect, CV_32F, 0.3);
    dark.image.convertTo(diff, CV_32F);
    EXPECT_LE(cv::norm(diff - expect, cv::NORM_INF), 0.5 * 0.3 + 0.5 + 1e-3);  // two roundings
    EXPECT_NEAR(cv::mean(dark.image)[0], 0.3 * 120, 2.0);
    s.exposure_gain = 1.8;
    s.plate_level = 150;  // 270 after the gain
    const SceneFrame bright = SceneGenerator(s, 3).render(0);
    EXPECT_GT(cv::countNonZero(bright.image == 255), 0.5 * 320 * 240);
    // The calibration line (bright) is clipped where the plate already saturates.
    EXPECT_LT(bright.visible_fraction[kCalibration], ref.visible_fraction[kCalibration]);
}

TEST(SceneGenerator, VignettingDarkensTheCornersNotTheCentre) {
    SceneSpec s = clean_spec(320, 240);
    s.lines_visible = false;
    s.vignetting = 1.0;
    const SceneFrame f = SceneGenerator(s, 3).render(0);
    EXPECT_NEAR(f.image.at<std::uint8_t>(120, 160), 120, 1);
    EXPECT_NEAR(f.image.at<std::uint8_t>(0, 0), 0.3 * 120, 1);
    EXPECT_NEAR(f.image.at<std::uint8_t>(239, 319), 0.3 * 120, 1);
    const double mid = f.image.at<std::uint8_t>(60, 80);  // rho^2 = 1/4
    EXPECT_NEAR(mid, 120 * (1 - 0.7 * 0.25), 1.5);
}

// A vertical box blur leaves vertical lines where they were and smears a
// horizontal mark over `length` rows.
TEST(SceneGenerator, MotionBlurSmearsAlongTheVerticalOnly) {
    SceneSpec s = clean_spec(640, 480);
    s.blur_px = 0;
    const SceneFrame sharp = SceneGenerator(s, 5).render(0);
    s.motion_blur_px = 6;
    const SceneFrame blurred = SceneGenerator(s, 5).render(0);
    // Straight-down straight lines are constant along columns: unchanged.
    for (int y : {100, 240, 400}) {
        const auto* a = sharp.image.ptr<std::uint8_t>(y);
        const auto* b = blurred.image.ptr<std::uint8_t>(y);
        for (int x = 0; x < 640; ++x) ASSERT_NEAR(a[x], b[x], 1) << "x " << x << " y " << y;
    }
    // A nick (dark disc) becomes taller than it is wide.
    s.motion_blur_px = 0;
    s.nicks = 1;
    s.lines_visible = false;
    const SceneFrame dots = SceneGenerator(s, 5).render(0);
    s.motion_blur_px = 6;
    const SceneFrame streaks = SceneGenerator(s, 5).render(0);
    cv::Mat d0 = dots.image < 118, d1 = streaks.image < 119;
    const cv::Mat rows0 = d0.clone(), rows1 = d1.clone();
    cv::Mat colsum0, colsum1, rowsum0, rowsum1;
    cv::reduce(d0 / 255, colsum0, 0, cv::REDUCE_SUM, CV_32S);  // per column
    cv::reduce(d1 / 255, colsum1, 0, cv::REDUCE_SUM, CV_32S);
    cv::reduce(d0 / 255, rowsum0, 1, cv::REDUCE_SUM, CV_32S);  // per row
    cv::reduce(d1 / 255, rowsum1, 1, cv::REDUCE_SUM, CV_32S);
    ASSERT_GT(cv::countNonZero(d0), 20);
    // More rows touched, not more columns.
    EXPECT_GT(cv::countNonZero(rowsum1), cv::countNonZero(rowsum0) + 10);
    EXPECT_LE(cv::countNonZero(colsum1), cv::countNonZero(colsum0) + 2);
}

TEST(SceneGenerator, LateralOscillationMovesTheLinesQuickly) {
    SceneSpec s = clean_spec(640, 480);
    s.drift_mm_per_frame = 0;
    s.lateral_osc_mm = 6;
    s.lateral_osc_period_frames = 16;
    const SceneGenerator gen(s, 2);
    double fastest = 0;
    for (std::uint64_t n = 0; n < 16; ++n) {
        const SceneFrame a = gen.render(n), b = gen.render(n + 1);
        const double expect = s.calibration_x_mm + 6 * std::sin(2 * std::numbers::pi * static_cast<double>(n) / 16);
        EXPECT_NEAR(a.lateral_mm[kCalibration], expect, 1e-9);
        EXPECT_NEAR(a.lateral_mm[kGroove] - a.lateral_mm[kCalibration], s.line_spacing_mm, 1e-9);
        fastest = std::max(fastest, std::abs(b.truth_x[kGroove][479] - a.truth_x[kGroove][479]));
        // The heading is the path's, not changed by the sideways motion.
        EXPECT_NEAR(a.heading_deg, 0.0, 1e-12);
    }
    EXPECT_GT(fastest, 10.0);  // px per frame
}

TEST(SceneGenerator, GrindingStreaksAreOnThePlate) {
    SceneSpec s = clean_spec(320, 240);
    s.lines_visible = false;
    s.grinding = 1.0;
    s.blur_px = 0;
    s.travel_mm_per_frame = 8 * s.camera.mm_per_px(0);
    const SceneGenerator gen(s, 31);
    int marked = 0;
    for (std::uint64_t n = 0; n < 6; ++n) {
        const SceneFrame f = gen.render(n);
        marked += cv::countNonZero(f.image != 120) > 0.05 * 320 * 240;
        // Moves with the plate (exactly 8 rows per frame).
        const SceneFrame g = gen.render(n + 1);
        cv::Mat diff;
        cv::absdiff(f.image(cv::Rect(0, 0, 320, 230)), g.image(cv::Rect(0, 8, 320, 230)), diff);
        EXPECT_LE(cv::norm(diff, cv::NORM_INF), 1.0);
    }
    EXPECT_GE(marked, 3);  // at density 1 most views hold some band
}

TEST(SceneGenerator, LineWidthsAcrossTheFullRange) {
    for (double w : {0.2, 1.5}) {
        SceneSpec s = clean_spec(640, 480);
        s.calibration_width_mm = w;
        s.groove_width_mm = w;
        s.calibration_contrast = 40;
        s.groove_contrast = 60;
        const SceneFrame f = SceneGenerator(s, 6).render(0);
        const auto* row = f.image.ptr<std::uint8_t>(240);
        const double mmpx = s.camera.mm_per_px(240);
        for (int i = 0; i < 2; ++i) {
            const double xt = f.truth_x[i][240];
            // Integrated contrast across the line = contrast x width (area coverage is exact).
            double sum = 0;
            for (int x = static_cast<int>(xt) - 20; x <= static_cast<int>(xt) + 20; ++x) sum += std::abs(row[x] - 120.0);
            const double c = i == kCalibration ? 40 : 60;
            EXPECT_NEAR(sum * mmpx, c * w, 0.1 * c * w + 2 * mmpx) << "line " << i << " width " << w;
        }
    }
    // Wide bevel plus a wide kerf.
    SceneSpec s = clean_spec(640, 480);
    s.groove = GrooveStyle::kBevel;
    s.bevel_width_mm = 12;
    s.gap_width_mm = 5;
    s.calibration_x_mm = -30;
    s.bevel_contrast = 40;
    const SceneFrame f = SceneGenerator(s, 6).render(0);
    const auto* row = f.image.ptr<std::uint8_t>(240);
    const double xt = f.truth_x[kGroove][240], mmpx = s.camera.mm_per_px(240);
    EXPECT_GT(std::abs(row[static_cast<int>(xt + 6 / mmpx)] - 120), 5);    // inside the bevel
    EXPECT_LT(row[static_cast<int>(xt + 14.5 / mmpx)], 60);                 // in the kerf
    EXPECT_EQ(row[static_cast<int>(xt + 19 / mmpx)], 120);                  // plate beyond
}

}  // namespace
}  // namespace seamtrack::vision
