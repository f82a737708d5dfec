// A mirrored setup (a job with line_order: left): the groove is left of the
// calibration line in the image, the engine expects it right (docs/algorithm.md,
// known limits). The pipeline flips each frame horizontally before the engine,
// whose geometry has the mirrored principal point, and maps the result back to
// the camera's own image here, so everything downstream (registers, /status,
// the snapshot) describes the image as the camera sees it:
//   - image x: x = (width - 1) - x_flipped (the line model mirrored);
//   - offsets, heading, curvature: + = right in the camera's image, as for any job
//     (negated from the flipped frame's); the groove offset is then below the
//     calibration offset;
//   - spacing: the distance between the lines, positive, as for any job.
// vision/ stays as it is: the mirror is a property of the installation.
#pragma once

#include "vision/camera_geometry.hpp"
#include "vision/measurement.hpp"

namespace seamtrack::service {

// The principal point's x in the flipped frame.
inline double mirror_cx(const vision::CameraGeometry& g) { return (g.width - 1) - g.cx; }

// The line pair of the flipped frame in the camera's image of `width` columns.
vision::LinePairModel mirror_model(const vision::LinePairModel& m, int width);

// The engine's result on the flipped frame, in the camera's image.
vision::Measurement mirror_measurement(vision::Measurement m, int width);

}  // namespace seamtrack::service
