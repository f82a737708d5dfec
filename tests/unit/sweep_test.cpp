// The sweep tool's parts (service/eval/sweep.*): the scenario draw, the scoring
// of one sequence against eval's, the reliability/ECE arithmetic and the
// logistic fit behind --fit-confidence.
#include "service/eval/sweep.hpp"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <sstream>

#include <gtest/gtest.h>

#include "dataset/dataset.hpp"
#include "service/eval/evaluator.hpp"
#include "service/eval/synth.hpp"
#include "service/eval/synth_cli.hpp"
#include "vision/random.hpp"

namespace seamtrack::eval {
namespace {

namespace fs = std::filesystem;

TEST(Sweep, ScenarioDrawIsDeterministicAndInRange) {
    std::set<int> forced;
    for (int i = 0; i < 72; ++i) {
        const SweepScenario a = draw_scenario(5, i, 30, 0.4), b = draw_scenario(5, i, 30, 0.4);
        EXPECT_EQ(a.scene_seed, b.scene_seed);
        EXPECT_EQ(a.spec.camera.width, b.spec.camera.width);
        EXPECT_EQ(a.spec.exposure_gain, b.spec.exposure_gain);
        EXPECT_NE(a.scene_seed, draw_scenario(6, i, 30, 0.4).scene_seed);
        forced.insert(a.forced);
        const auto& s = a.spec;
        EXPECT_GE(s.exposure_gain, 0.3);
        EXPECT_LE(s.exposure_gain, 1.8);
        EXPECT_GE(s.noise_sigma, 2.0);
        EXPECT_LE(s.noise_sigma, 8.0);
        EXPECT_LE(s.motion_blur_px, 6.0);
        EXPECT_GE(s.calibration_width_mm, 0.2);
        EXPECT_LE(s.calibration_width_mm, 1.5);
        EXPECT_LE(s.bevel_width_mm, 12.0);
        EXPECT_LE(s.gap_width_mm, 5.0);
        EXPECT_LE(std::abs(s.line_spacing_mm / a.prior_spacing_mm - 1), 0.15 + 1e-12);
        EXPECT_LE(s.travel_mm_per_frame, 5.0);
        EXPECT_LE(std::abs(s.curvature_per_m), 5.0);
        EXPECT_LE(s.camera.pitch_deg, 20.0);
        EXPECT_TRUE(s.camera.width == 640 || s.camera.width == 768 || s.camera.width == 1024 || s.camera.width == 1280);
    }
    // Every bucket but "all" and "washed-out line", which is measured on the frames only.
    EXPECT_EQ(forced.size(), sweep_bucket_names().size() - 2);
    EXPECT_EQ(sweep_bucket_names()[static_cast<std::size_t>(sweep_washed_out_bucket())], "washed-out line");
    EXPECT_EQ(forced.count(sweep_washed_out_bucket()), 0u);
    EXPECT_EQ(sweep_bucket_names().size(), sweep_bucket_definitions().size());
}

// The `synth` command a sweep sequence names (--per-sequence) is parsed by synth's own
// option table back to the same scene: written out again it is the same command. So the
// regression tests that rebuild a sequence from that string (tests/support/sweep_scenes.hpp)
// run the sequence the sweep ran, and a flag renamed on one side fails here.
TEST(Sweep, EverySequencesSynthCommandParsesBackToTheSameScene) {
    for (int i = 0; i < 360; ++i) {
        // The 300 of the full sweep, then the first 60 of its plates with no line pair.
        const SweepScenario sc = i < 300 ? draw_scenario(1, i, 30, 0.4) : draw_no_pair_scenario(1, i - 300, 30, 0.4);
        const std::string cmd = synth_command(sc, 30, "out");
        const std::string head = "seamtrack synth out ";
        ASSERT_EQ(cmd.rfind(head, 0), 0u) << cmd;
        const SynthOptions o = parse_synth_args(cmd.substr(head.size()));
        SweepScenario back = sc;
        back.spec = o.spec;
        back.scene_seed = o.seed;
        back.prior_spacing_mm = o.prior_spacing_mm;
        back.lines_end = o.lines_end;
        EXPECT_EQ(synth_command(back, o.frames, "out"), cmd) << "sequence " << i;
        EXPECT_EQ(o.lines_end, sc.lines_end) << "sequence " << i;
    }
}

TEST(Sweep, SynthOptionsRefuseWhatTheCommandDoesNotTake) {
    EXPECT_THROW(parse_synth_args("--width 768 --no-such-option 1"), std::invalid_argument);
    EXPECT_THROW(parse_synth_args("--width 5"), std::invalid_argument);  // below 16 px
    EXPECT_THROW(parse_synth_args("--groove ridge"), std::invalid_argument);
    const SynthOptions o = parse_synth_args("--width 1280 --height 1024 --groove bevel --calibration-dark");
    EXPECT_EQ(o.spec.camera.width, 1280);
    EXPECT_DOUBLE_EQ(o.spec.camera.focal_px, 1700.0 * 1280 / 640);  // synth's defaults, as the command fills them
    EXPECT_DOUBLE_EQ(o.spec.camera.cx, 639.5);
    EXPECT_EQ(o.spec.groove, vision::GrooveStyle::kBevel);
    EXPECT_FALSE(o.spec.calibration_bright);
}

// The sweep's in-memory scoring is eval's: the same sequence written by synth
// (with the prior in meta.json) and run by `seamtrack eval` scores the same.
TEST(Sweep, SequenceScoresLikeEvalOnTheWrittenDataset) {
    SweepScenario sc = draw_scenario(3, 7, 4, 0.0);  // index 7: forced 'spacing off prior'
    const SweepSequence q = run_sequence(sc, 4);
    const fs::path dir = fs::temp_directory_path() / ("seamtrack_sweep_test_" + std::to_string(::getpid()));
    SynthOptions so;
    so.spec = sc.spec;
    so.frames = 4;
    so.seed = sc.scene_seed;
    so.prior_spacing_mm = sc.prior_spacing_mm;
    so.force = true;
    write_synth_dataset(dir, so);
    for (int mode = 0; mode < kSweepModes; ++mode) {
        EvalOptions eo;
        eo.mode = kSweepModeNames[static_cast<std::size_t>(mode)];
        eo.threads = 1;
        const EvalResult r = run_eval(dir, eo);
        ASSERT_EQ(r.score.err.size(), 4u);
        for (int n = 0; n < 4; ++n)
            for (int line = 0; line < 2; ++line) {
                const double a = q.frames[static_cast<std::size_t>(mode)][static_cast<std::size_t>(n)].err[static_cast<std::size_t>(line)];
                const double b = r.score.err[static_cast<std::size_t>(n)][static_cast<std::size_t>(line)];
                if (std::isinf(b)) {
                    EXPECT_TRUE(std::isinf(a));
                } else {
                    EXPECT_NEAR(a, b, 2e-3) << "mode " << mode << " frame " << n << " line " << line;  // truth.csv: 3 decimals
                }
                EXPECT_DOUBLE_EQ(q.frames[static_cast<std::size_t>(mode)][static_cast<std::size_t>(n)].conf[static_cast<std::size_t>(line)],
                                 r.predictions.entries.at({n, line}).confidence);
            }
    }
    EXPECT_DOUBLE_EQ(q.tol_px, 2.0 * std::max(1.0, sc.spec.camera.width / 768.0));
    fs::remove_all(dir);
    // The synth command names every knob the sweep sets.
    const std::string cmd = synth_command(sc, 4, "out");
    for (const char* k : {"--exposure", "--motion-blur", "--prior-spacing", "--lateral-osc", "--grinding", "--kerf"})
        EXPECT_NE(cmd.find(k), std::string::npos) << k;
}

// A plate clipped white across both lines (seed 1's sequence 15: exposure 1.75, glare 0.9)
// leaves nothing of the calibration line to see: the sweep flags those frames, and neither
// mode asserts them. A scene with its lines in view has none flagged.
TEST(Sweep, FramesWhereALineIsClippedWhiteEverywhereAreFlaggedAndNotAsserted) {
    const auto scenario = [](const std::string& args) {
        const SynthOptions so = parse_synth_args(args);
        SweepScenario sc;
        sc.spec = so.spec;
        sc.scene_seed = so.seed;
        sc.prior_spacing_mm = so.prior_spacing_mm;
        return sc;
    };
    const SweepSequence q = run_sequence(
        scenario("--force --frames 3 --seed 12660530794406084121 --width 1024 --height 768 --focal 2514.76256 "
                 "--cx 511.5 --cy 383.5 --camera-height 260.3401725 --pitch 6.957560247 --spacing 36.42188455 "
                 "--prior-spacing 36.64120886 --calibration-x -23.80680866 --heading 0 --curvature 0 "
                 "--drift 0.03543059518 --travel 2.060423796 --groove bevel --wear 0.01382284749 --rust 0.5549950725 "
                 "--scratches 0.6321274489 --scratches-parallel 0.6543151738 --glare 0.9111808743 "
                 "--flame 0.4918650546 --noise 3.460705074 --texture 0.5463998776 --nicks 0.1291833468 "
                 "--blur 0.6074676598 --plate-level 88.85244038 --calibration-width 0.842331962 "
                 "--calibration-contrast 54.05827739 --groove-width 0.31172478 --groove-contrast 83.20645782 "
                 "--bevel-width 6.897358863 --kerf 4.300440989 --bevel-contrast 29.59521706 --bevel-sign 1 "
                 "--exposure 1.749343953"),
        3);
    ASSERT_EQ(q.measured.line_unseen.size(), 3u);
    EXPECT_EQ(q.measured.unseen_line_frames(), 3);
    for (int mode = 0; mode < kSweepModes; ++mode)
        for (const SweepFrame& f : q.frames[static_cast<std::size_t>(mode)])
            EXPECT_LT(std::min(f.conf[0], f.conf[1]), 0.5) << kSweepModeNames[static_cast<std::size_t>(mode)];

    const SweepSequence clean = run_sequence(draw_scenario(1, 0, 3, 0.0), 3);
    ASSERT_EQ(clean.measured.line_unseen.size(), 3u);
    EXPECT_EQ(clean.measured.unseen_line_frames(), 0);
}

// The plates with no line pair: half show none on any frame, half lose their lines a third
// of the way in. In memory and as written by synth, the frames from lines_end on have no
// truth, and the lines are there before it.
TEST(Sweep, NoPairSequencesShowTheirLinesOnlyBeforeTheyEnd) {
    std::set<std::uint64_t> seeds;
    for (int i = 0; i < 4; ++i) {
        const SweepScenario sc = draw_no_pair_scenario(1, i, 6, 0.0);
        EXPECT_EQ(sc.lines_end, i % 2 == 0 ? 0 : 2) << i;
        EXPECT_NE(sc.scene_seed, draw_scenario(1, i, 6, 0.0).scene_seed) << "a set of its own";
        seeds.insert(sc.scene_seed);
        const SweepSequence q = run_sequence(sc, 6);
        for (int mode = 0; mode < kSweepModes; ++mode)
            for (int n = 0; n < 6; ++n)
                for (int line = 0; line < 2; ++line) {
                    const double e = q.frames[static_cast<std::size_t>(mode)][static_cast<std::size_t>(n)]
                                         .err[static_cast<std::size_t>(line)];
                    // No truth: missed whatever the engine says.
                    if (n >= sc.lines_end) {
                        EXPECT_TRUE(std::isinf(e)) << i << " " << mode << " " << n;
                    }
                }
    }
    EXPECT_EQ(seeds.size(), 4u);

    const SweepScenario sc = draw_no_pair_scenario(1, 1, 6, 0.0);
    const fs::path dir = fs::temp_directory_path() / ("seamtrack_sweep_nopair_" + std::to_string(::getpid()));
    SynthOptions so = parse_synth_args(synth_command(sc, 6, "out").substr(std::string("seamtrack synth out ").size()));
    so.force = true;
    write_synth_dataset(dir, so);
    const SeamTable truth = read_table(dir / "truth.csv");
    int with_lines = 0, without = 0;
    for (const auto& [key, e] : truth.entries) {
        const bool any = std::any_of(e.x.begin(), e.x.end(), [](double x) { return std::isfinite(x); });
        if (key.first < sc.lines_end) {
            EXPECT_TRUE(any) << "frame " << key.first;
            with_lines += any;
        } else {
            EXPECT_FALSE(any) << "frame " << key.first;
            without += !any;
        }
    }
    EXPECT_EQ(with_lines, 2 * 2);
    EXPECT_EQ(without, 4 * 2);
    fs::remove_all(dir);
}

// A run counts the frames without lines, and --ci fails on any of them made valid.
TEST(Sweep, AValidFrameWithNoLinePairFailsTheFloors) {
    SweepOptions opt;
    opt.sequences = 1;
    opt.no_pair_sequences = 2;  // one blank plate, one whose lines end at frame 1 (4 / 3)
    opt.frames = 4;
    opt.large_share = 0;
    SweepResult r = run_sweep(opt);
    ASSERT_EQ(r.no_pair.size(), 2u);
    for (int mode = 0; mode < kSweepModes; ++mode) {
        const NoPairStats& st = r.no_pair_stats[static_cast<std::size_t>(mode)];
        EXPECT_EQ(st.sequences, 2);
        EXPECT_EQ(st.frames, 4 + 3);
        EXPECT_EQ(st.valid_frames, 0);
    }
    const auto mentions_no_pair = [](const std::vector<std::string>& lines) {
        return std::any_of(lines.begin(), lines.end(),
                           [](const std::string& l) { return l.find("no line pair") != std::string::npos; });
    };
    EXPECT_FALSE(mentions_no_pair(sweep_floor_checks(r)));
    EXPECT_FALSE(mentions_no_pair(sweep_ci_checks(r)));
    r.no_pair_stats[1].valid_frames = 1;
    r.no_pair_stats[1].after_end_valid = 1;
    EXPECT_TRUE(mentions_no_pair(sweep_floor_checks(r)));
    EXPECT_TRUE(mentions_no_pair(sweep_ci_checks(r)));
    const nlohmann::json j = sweep_summary_json(r, opt);
    EXPECT_EQ(j["no_line_pair"]["track"]["valid_frames"], 1);
    EXPECT_EQ(j["no_line_pair"]["detect"]["frames"], 7);
}

TEST(Sweep, ReliabilityBinsAndEce) {
    std::vector<std::pair<double, bool>> s;
    for (int i = 0; i < 10; ++i) s.emplace_back(0.95, i < 9);  // bin 9: conf 0.95, 90% right
    for (int i = 0; i < 10; ++i) s.emplace_back(0.0, false);   // not found: bin 0, 0% right
    s.emplace_back(1.0, true);                                 // 1.0 falls in the last bin
    const Reliability r = reliability(s);
    EXPECT_EQ(r.samples, 21);
    EXPECT_EQ(r.bins[0].count, 10);
    EXPECT_EQ(r.bins[9].count, 11);
    EXPECT_NEAR(r.bins[9].share_correct, 10.0 / 11, 1e-12);
    EXPECT_NEAR(r.bins[9].mean_conf, (9.5 + 1.0) / 11, 1e-12);
    EXPECT_NEAR(r.ece, 11.0 / 21 * std::abs(10.0 / 11 - 10.5 / 11), 1e-12);
}

TEST(Sweep, LogisticFitRecoversCoefficients) {
    constexpr int D = vision::kConfidenceFeatures;
    vision::LogisticModel truth;
    truth.bias = 0.5;
    for (int j = 0; j < D; ++j) truth.weight[static_cast<std::size_t>(j)] = (j % 2 ? -1.0 : 1.5) / (1 + j);
    truth.weight[D - 1] = 0;  // the last feature is constant below
    vision::Rng rng(11);
    std::vector<vision::ConfidenceFeatures> x;
    std::vector<int> y;
    for (int i = 0; i < 40000; ++i) {
        vision::ConfidenceFeatures f{};
        for (int j = 0; j < D - 1; ++j) f[static_cast<std::size_t>(j)] = rng.uniform(-2, 2) * (1 + j) + j;  // raw scales differ
        f[D - 1] = 3.0;
        const double p = vision::logistic_probability(f, truth);
        x.push_back(f);
        y.push_back(rng.uniform() < p ? 1 : 0);
    }
    x.push_back({});
    x.back()[0] = std::nan("");  // skipped
    y.push_back(1);
    const LogisticFit fit = fit_logistic(x, y, 1.0);
    EXPECT_EQ(fit.skipped, 1);
    EXPECT_EQ(fit.samples, 40000);
    EXPECT_EQ(fit.model.weight[D - 1], 0.0);
    for (int j = 0; j < D - 1; ++j)
        EXPECT_NEAR(fit.model.weight[static_cast<std::size_t>(j)], truth.weight[static_cast<std::size_t>(j)], 0.06)
            << "feature " << j;
    // The bias absorbs the constant feature and the offsets: compare predictions instead.
    double worst = 0;
    for (int i = 0; i < 200; ++i)
        worst = std::max(worst, std::abs(vision::logistic_probability(x[static_cast<std::size_t>(i)], fit.model) -
                                         vision::logistic_probability(x[static_cast<std::size_t>(i)], truth)));
    EXPECT_LT(worst, 0.05);
    EXPECT_GT(fit.log_loss, 0.0);
    EXPECT_LT(fit.log_loss, std::log(2.0));
}

TEST(Sweep, CoefficientsFileHasTheIncludeFormat) {
    FitResult r;
    r.asserted.model.bias = -3;
    r.withheld.model.bias = 2;
    for (int j = 0; j < vision::kConfidenceFeatures; ++j) {
        r.asserted.model.weight[static_cast<std::size_t>(j)] = 0.25 * j - 1e-7;
        r.withheld.model.weight[static_cast<std::size_t>(j)] = -0.5 * j;
    }
    r.asserted.samples = 10, r.asserted.positives = 5;
    FitOptions fo;
    fo.command = "seamtrack sweep --fit-confidence x.inc";
    const fs::path p = fs::temp_directory_path() / ("seamtrack_coeff_" + std::to_string(::getpid()) + ".inc");
    write_coefficients(p.string(), r, fo);
    std::ifstream in(p);
    std::stringstream ss;
    ss << in.rdbuf();
    fs::remove(p);
    std::string code;  // without comment lines
    std::istringstream lines(ss.str());
    for (std::string l; std::getline(lines, l);)
        if (l.rfind("//", 0) != 0) code += l + "\n";
    EXPECT_NE(ss.str().find(fo.command), std::string::npos);
    std::string num = R"(-?[0-9]+(\.[0-9]*)?(e[-+]?[0-9]+)?)";
    std::string list = num;
    for (int j = 1; j < vision::kConfidenceFeatures; ++j) list += ", " + num;
    EXPECT_TRUE(std::regex_match(code, std::regex("\\{-3\\.0,\n \\{" + list + "\\}\\},\n\\{2\\.0,\n \\{" + list +
                                                  "\\}\\}\n")))
        << code;
}

// The compiled model's contract: calibration may withdraw an assertion the gate makes,
// never make one the gate withholds.
TEST(Sweep, CalibrationNeverAssertsWhatTheGateWithholds) {
    vision::ConfidenceModel m;
    m.asserted.bias = -10;  // would withdraw every asserted line
    m.withheld.bias = 10;   // would assert every withheld one
    vision::ConfidenceFeatures f{};
    f[vision::kGateFeature] = 0.49;
    EXPECT_LE(vision::calibrated_confidence(f, m), vision::kWithheldMax);
    EXPECT_LT(vision::kWithheldMax, 0.5);
    f[vision::kGateFeature] = 0.5;
    EXPECT_LT(vision::calibrated_confidence(f, m), 0.01);
    // And the compiled coefficients keep it too, over the gate's range.
    for (double g = 0; g < vision::kGateAsserts; g += 0.01) {
        f[vision::kGateFeature] = g;
        EXPECT_LT(vision::calibrated_confidence(f), 0.5) << "gate " << g;
    }
}

}  // namespace
}  // namespace seamtrack::eval
