#include "sim/scene_loop.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace seamtrack::vision {

SceneSpec SceneLoop::frame_spec(int i) const {
    SceneSpec s = scene;
    const int n = std::max(1, frames);
    s.calibration_x_mm += wobble_mm * std::sin(2.0 * std::numbers::pi * i / n);
    return s;
}

std::array<double, 2> SceneLoop::truth_lateral_mm(int i) const {
    const SceneSpec s = frame_spec(i);
    return {s.calibration_x_mm, s.calibration_x_mm + s.line_spacing_mm};
}

SceneFrame SceneLoop::render(int i) const { return SceneGenerator(frame_spec(i), seed).render(0); }

}  // namespace seamtrack::vision
