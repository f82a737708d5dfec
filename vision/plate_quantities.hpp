// Plate quantities at an image row: what the engine reports at the torch row
// (offsets, spacing, heading, curvature on the plate). Pure functions, no I/O.
// The same quantities as the scene generator's exact truth: sim/plate_truth.hpp.
#pragma once

#include <array>

#include "vision/camera_geometry.hpp"
#include "vision/line_model.hpp"

namespace seamtrack::vision {

// What the engine reports at the torch row (Measurement's mm fields).
struct PlateQuantities {
    bool valid = false;                     // false: the row is at or above the horizon; all fields 0
    std::array<double, 2> offset_mm{0, 0};  // X of each line (index LineId) at the row's plate Z, + = right of cx
    double spacing_mm = 0;                  // groove - calibration
    double heading_deg = 0;                 // atan(dX/dZ) of the groove at that Z, + = drifting right
    double curvature_per_m = 0;             // X'' / (1 + X'^2)^1.5 of the groove at that Z, 1/m
    double z_mm = 0;                        // plate Z of the row
};

// The groove's path on the plate X(Z) is the model's image curve x(y) seen
// through the camera; its derivatives at the row's Z follow analytically from
// the model's x, dx/dy and d2x/dy2 at that row (exact, any pitch, any row,
// including the image borders; docs/algorithm.md section 10).
PlateQuantities plate_quantities(const CameraGeometry& cam, const LinePairModel& m, double torch_row);

}  // namespace seamtrack::vision
