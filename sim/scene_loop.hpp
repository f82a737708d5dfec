// The scene the simulated camera serves (service/sources/simulated_camera):
// a loop of `frames` pre-rendered frames. Loop frame i is
// SceneGenerator(frame_spec(i), seed).render(0) with
//   frame_spec(i).calibration_x_mm = scene.calibration_x_mm + wobble_mm * sin(2 pi i / frames),
// so the plate texture is the same in every frame, the lines sway smoothly
// and the loop is seamless. Pure and deterministic, like the generator.
#pragma once

#include <array>
#include <cstdint>

#include "sim/scene_generator.hpp"

namespace seamtrack::vision {

struct SceneLoop {
    SceneSpec scene;          // includes camera geometry incl. width/height
    std::uint64_t seed = 7;
    int frames = 48;          // loop length (taken as at least 1)
    double wobble_mm = 1.5;   // amplitude of the lateral sway

    // The spec loop frame i is rendered from.
    SceneSpec frame_spec(int i) const;
    // Lateral position (mm, at Z = 0) of {calibration, groove} in loop frame i:
    // frame_spec(i).calibration_x_mm, and that + line_spacing_mm.
    std::array<double, 2> truth_lateral_mm(int i) const;
    SceneFrame render(int i) const;
};

}  // namespace seamtrack::vision
