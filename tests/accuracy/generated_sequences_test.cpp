// Accuracy on sequences of our own generator (never tuned to the samples):
// several resolutions, pitches, paths, groove styles and distractor levels,
// scored the way score.py scores (2 px per 768 px of width).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "vision/groove_detector.hpp"
#include "vision/scene_generator.hpp"

using namespace seamtrack::vision;

namespace {

struct Case {
    const char* name;
    int w, h;
    double pitch, curvature, heading, flame, glare, rust, scratches;
    GrooveStyle groove;
    bool bright_cal;
};

CameraGeometry camera(int w, int h, double pitch) {
    CameraGeometry g;
    g.width = w; g.height = h; g.cx = (w - 1) / 2.0; g.cy = (h - 1) / 2.0;
    g.focal_px = 1700.0 * w / 640.0; g.pitch_deg = pitch; g.height_mm = 260;
    return g;
}

struct Tally { int frames = 0, both = 0, asserted = 0, confident_wrong = 0; };

Tally run(const Case& c, int frames, std::uint64_t seed) {
    SceneSpec s;
    s.camera = camera(c.w, c.h, c.pitch);
    s.curvature_per_m = c.curvature;
    s.heading_deg = c.heading;
    s.flame = c.flame;
    s.glare = c.glare;
    s.rust = c.rust;
    s.scratches = c.scratches;
    s.groove = c.groove;
    s.calibration_bright = c.bright_cal;
    s.drift_mm_per_frame = 0.05;
    SceneGenerator gen(s, seed);
    DetectorConfig dc;
    dc.camera = s.camera;
    dc.line_spacing_mm = s.line_spacing_mm;
    GrooveDetector det(dc);
    const double tol = 2.0 * std::max(1.0, c.w / 768.0);
    Tally t;
    for (int n = 0; n < frames; ++n) {
        const SceneFrame f = gen.render(n);
        const Measurement m = det.detect(f.image, n);
        bool good = m.found;
        for (int line = 0; line < 2 && good; ++line) {
            double e = 0;
            int k = 0;
            for (int y = 0; y < c.h; y += 4) {
                const double tx = f.truth_x[line][y];
                if (!std::isfinite(tx) || tx < 0 || tx >= c.w) continue;
                e += std::abs(m.model.x(line, y) - tx);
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
    return t;
}

}  // namespace

TEST(GeneratedSequences, DetectionAloneIsRightAndNeverConfidentlyWrong) {
    const Case cases[] = {
        {"straight-down-engraved-640", 640, 480, 0, 0, 0, 0, 0.3, 0.6, 0.6, GrooveStyle::kEngraved, true},
        {"pitched-curved-bevel-640", 640, 480, 12, 3, 3, 0, 0.7, 0.4, 0.5, GrooveStyle::kBevel, false},
        {"flame-bevel-768", 768, 576, 5, 0, -2, 0.7, 0.3, 0.3, 0.5, GrooveStyle::kBevel, true},
        {"pitched-engraved-1280", 1280, 1024, 15, -2, 0, 0.2, 0.4, 0.5, 0.6, GrooveStyle::kEngraved, false},
    };
    Tally all;
    for (const Case& c : cases) {
        const Tally t = run(c, 25, 1234);
        std::printf("%-28s frames %d acc_both %.3f asserted %.3f confident_wrong %.3f\n", c.name, t.frames,
                    double(t.both) / t.frames, double(t.asserted) / t.frames, double(t.confident_wrong) / t.frames);
        EXPECT_GE(double(t.both) / t.frames, 0.9) << c.name;
        EXPECT_LE(t.confident_wrong, 0) << c.name;
        all.frames += t.frames; all.both += t.both; all.confident_wrong += t.confident_wrong;
    }
    EXPECT_GE(double(all.both) / all.frames, 0.95);
}
