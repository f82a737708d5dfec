// Accuracy on sequences of our own generator (never tuned to the samples):
// several resolutions, pitches, paths, groove styles and distractor levels,
// each with three seeds, through detection alone (GrooveDetector on every
// frame) and through the tracking engine (TrackingEngine over the sequence),
// scored the way score.py scores (2 px per 768 px of width; asserted = the
// smaller confidence >= 0.5; confident_wrong = asserted but a line wrong).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "sim/scene_generator.hpp"
#include "vision/groove_detector.hpp"
#include "vision/tracking_engine.hpp"
#include "tests/support/vision_scenes.hpp"

using namespace seamtrack::vision;
using seamtrack::test::centred_camera;
using seamtrack::test::detector_config_for;

namespace {

constexpr int kFrames = 25;
constexpr std::uint64_t kSeeds[] = {1234, 77, 90210};

struct Case {
    const char* name;
    int w, h;
    double pitch, curvature, heading, flame, glare, rust, scratches;
    GrooveStyle groove;
    bool bright_cal;
};

const Case kCases[] = {
    {"straight-down-engraved-640", 640, 480, 0, 0, 0, 0, 0.3, 0.6, 0.6, GrooveStyle::kEngraved, true},
    {"pitched-curved-bevel-640", 640, 480, 12, 3, 3, 0, 0.7, 0.4, 0.5, GrooveStyle::kBevel, false},
    {"flame-bevel-768", 768, 576, 5, 0, -2, 0.7, 0.3, 0.3, 0.5, GrooveStyle::kBevel, true},
    {"pitched-engraved-1280", 1280, 1024, 15, -2, 0, 0.2, 0.4, 0.5, 0.6, GrooveStyle::kEngraved, false},
};

SceneSpec spec_for(const Case& c) {
    SceneSpec s;
    s.camera = centred_camera(c.w, c.h, c.pitch, 260);
    s.curvature_per_m = c.curvature;
    s.heading_deg = c.heading;
    s.flame = c.flame;
    s.glare = c.glare;
    s.rust = c.rust;
    s.scratches = c.scratches;
    s.groove = c.groove;
    s.calibration_bright = c.bright_cal;
    s.drift_mm_per_frame = 0.05;
    return s;
}

struct Tally {
    int frames = 0, both = 0, asserted = 0, confident_wrong = 0;
    void add(const Tally& t) {
        frames += t.frames; both += t.both; asserted += t.asserted; confident_wrong += t.confident_wrong;
    }
    double acc_both() const { return frames ? double(both) / frames : NAN; }
    double asserted_share() const { return frames ? double(asserted) / frames : NAN; }
    double confident_wrong_share() const { return frames ? double(confident_wrong) / frames : NAN; }
};

// Scores one frame as score.py does: both lines within tol on average over the
// rows (every 4th) where the truth lies inside the image.
void score(const Measurement& m, const SceneFrame& f, int w, Tally& t) {
    const double tol = 2.0 * std::max(1.0, w / 768.0);
    bool good = m.found;
    for (int line = 0; line < 2 && good; ++line) {
        double e = 0;
        int k = 0;
        for (std::size_t y = 0; y < f.truth_x[line].size(); y += 4) {
            const double tx = f.truth_x[line][y];
            if (!std::isfinite(tx) || tx < 0 || tx >= w) continue;
            e += std::abs(m.model.x(line, static_cast<double>(y)) - tx);
            ++k;
        }
        good = k > 0 && e / k <= tol;
    }
    const bool asserted = std::min(m.confidence[0], m.confidence[1]) >= 0.5;
    ++t.frames;
    t.both += good;
    t.asserted += asserted;
    t.confident_wrong += asserted && !good;
}

Tally run(const Case& c, std::uint64_t seed, bool track) {
    const SceneSpec s = spec_for(c);
    const SceneGenerator gen(s, seed);
    GrooveDetector det(detector_config_for(s));
    TrackingConfig tc;
    tc.travel_mm_per_frame = s.travel_mm_per_frame;
    TrackingEngine eng(detector_config_for(s), tc);
    Tally t;
    for (int n = 0; n < kFrames; ++n) {
        const SceneFrame f = gen.render(static_cast<std::uint64_t>(n));
        const auto id = static_cast<std::uint64_t>(n);
        score(track ? eng.process(f.image, id) : det.detect(f.image, id), f, c.w, t);
    }
    return t;
}

// Runs every case with every seed in one mode; bounds per case (all seeds
// together) and over everything.
struct Bounds {
    double case_acc_both, case_asserted, all_acc_both, all_asserted;
};

void run_all(bool track, const Bounds& b) {
    const int saved_threads = cv::getNumThreads();
    cv::setNumThreads(1);  // one core, as the runtime budget assumes
    const char* mode = track ? "track" : "detect";
    Tally all;
    for (const Case& c : kCases) {
        Tally per_case;
        for (std::uint64_t seed : kSeeds) {
            const Tally t = run(c, seed, track);
            std::printf("%s %-28s seed %-5llu frames %d acc_both %.3f asserted %.3f confident_wrong %.3f\n", mode,
                        c.name, static_cast<unsigned long long>(seed), t.frames, t.acc_both(), t.asserted_share(),
                        t.confident_wrong_share());
            EXPECT_EQ(t.frames, kFrames);
            EXPECT_EQ(t.confident_wrong, 0) << mode << " " << c.name << " seed " << seed;
            per_case.add(t);
        }
        EXPECT_GE(per_case.acc_both(), b.case_acc_both) << mode << " " << c.name;
        EXPECT_GE(per_case.asserted_share(), b.case_asserted) << mode << " " << c.name;
        all.add(per_case);
    }
    std::printf("%s all: frames %d acc_both %.3f asserted %.3f confident_wrong %.3f\n", mode, all.frames,
                all.acc_both(), all.asserted_share(), all.confident_wrong_share());
    EXPECT_EQ(all.frames, kFrames * static_cast<int>(std::size(kSeeds) * std::size(kCases)));
    EXPECT_GE(all.acc_both(), b.all_acc_both);
    EXPECT_GE(all.asserted_share(), b.all_asserted);
    EXPECT_EQ(all.confident_wrong, 0);
    cv::setNumThreads(saved_threads);
}

}  // namespace

// Overall, the figures the samples must meet (sample_datasets_test.cpp); per case
// (75 frames) a little less. Never a confidently wrong frame.
TEST(GeneratedSequences, DetectionAloneIsRightAndNeverConfidentlyWrong) {
    run_all(false, {.case_acc_both = 0.90, .case_asserted = 0.80, .all_acc_both = 0.95, .all_asserted = 0.90});
}

TEST(GeneratedSequences, TrackingIsRightAndNeverConfidentlyWrong) {
    run_all(true, {.case_acc_both = 0.95, .case_asserted = 0.90, .all_acc_both = 0.99, .all_asserted = 0.95});
}
