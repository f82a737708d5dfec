// Plate-frame truth of a rendered scene: the quantities the engine reports at
// the torch row (vision/plate_quantities.hpp), exact from the scene
// generator's path model. Pure functions, no I/O.
#pragma once

#include <array>

#include "sim/scene_generator.hpp"

namespace seamtrack::vision {

// Plate-frame truth of a rendered scene at one image row. The path on the plate
// (scene_generator.cpp, Path) is X(Zp) = x0 + tan_h Zp + kappa/2 Zp^2 with
// Zp = Z + travel; expanded about the camera's Z = 0 it is, per line i,
//   X_i(Z) = lateral_mm[i] + tan(heading_deg) Z + kappa/2 Z^2   (exact),
// both lines being the same curve shifted sideways by the spacing.
// All fields are NaN when the row is at or above the horizon.
struct PlateTruth {
    std::array<double, 2> offset_mm{0, 0};  // X of each line (index LineId) at the row's plate Z, mm
    double spacing_mm = 0;                  // groove - calibration, mm
    double heading_deg = 0;                 // atan(dX/dZ) of the groove at that Z, + = drifting right
    double curvature_per_m = 0;             // X'' / (1 + X'^2)^1.5 of the groove at that Z, 1/m
    double z_mm = 0;                        // plate Z of the row (forward of the point under the lens)
};

PlateTruth plate_truth_at_row(const SceneSpec& spec, const SceneFrame& f, double row);

}  // namespace seamtrack::vision
