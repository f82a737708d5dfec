#include "bench/hough_baseline.hpp"

#include <cmath>

#include <gtest/gtest.h>

#include "sim/scene_generator.hpp"
#include "tests/support/vision_scenes.hpp"

namespace seamtrack::vision {
namespace {

SceneSpec clean_spec(double pitch_deg, GrooveStyle style) {
    SceneSpec s;
    s.camera = test::centred_camera(768, 576, pitch_deg);  // focal 2040 px
    s.heading_deg = 2.0;
    s.groove = style;
    test::remove_distractors(s);
    s.noise_sigma = 2;
    return s;
}

TEST(HoughBaseline, FindsBothLinesOnCleanScene) {
    for (double pitch : {0.0, 10.0}) {
        for (GrooveStyle style : {GrooveStyle::kEngraved, GrooveStyle::kBevel}) {
            const SceneSpec s = clean_spec(pitch, style);
            const SceneFrame f = SceneGenerator(s, 17).render(2);
            HoughBaseline hb(test::detector_config_for(s));
            const Measurement m = hb.detect(f.image, 2);
            ASSERT_TRUE(m.found) << "pitch " << pitch;
            EXPECT_EQ(m.frame_id, 2u);
            // The bevel groove shows three edges; the baseline is allowed to blur them, not to miss the groove.
            const std::array<double, 2> tol{3.0, style == GrooveStyle::kBevel ? 15.0 : 3.0};
            for (int y = 30; y < s.camera.height; y += 60)
                for (int i = 0; i < 2; ++i) {
                    ASSERT_FALSE(std::isnan(f.truth_x[i][y]));
                    EXPECT_NEAR(m.model.x(i, y), f.truth_x[i][y], tol[i]) << "line " << i << " row " << y << " pitch " << pitch;
                }
            if (style == GrooveStyle::kEngraved) {
                EXPECT_NEAR(m.spacing_mm, s.line_spacing_mm, 0.5);
            }
        }
    }
}

TEST(HoughBaseline, NothingOnBlankPlate) {
    SceneSpec s = clean_spec(0.0, GrooveStyle::kEngraved);
    s.lines_visible = false;
    s.texture = 0;
    const SceneFrame f = SceneGenerator(s, 3).render(0);
    HoughBaseline hb(test::detector_config_for(s));
    EXPECT_FALSE(hb.detect(f.image, 0).found);
}

}  // namespace
}  // namespace seamtrack::vision
