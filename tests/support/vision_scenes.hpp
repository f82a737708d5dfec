// The cameras and scenes the vision and source tests generate, built one way:
// a camera centred on the image whose focal length scales with the width, the
// scene generator's distractors switched off, the detector configured from a
// scene. Each test keeps its own parameters and seeds; only the building is here.
#pragma once

#include "vision/camera_geometry.hpp"
#include "vision/groove_detector.hpp"
#include "sim/scene_generator.hpp"

namespace seamtrack::test {

// A w x h camera with the principal point at the image centre and a focal
// length of 1700 px per 640 px of width; the rest as CameraGeometry has it.
inline vision::CameraGeometry centred_camera(int w, int h, double pitch_deg = 0.0) {
    vision::CameraGeometry g;
    g.width = w;
    g.height = h;
    g.cx = (w - 1) / 2.0;
    g.cy = (h - 1) / 2.0;
    g.focal_px = 1700.0 * w / 640.0;
    g.pitch_deg = pitch_deg;
    return g;
}

// The same, `height_mm` above the plate.
inline vision::CameraGeometry centred_camera(int w, int h, double pitch_deg, double height_mm) {
    vision::CameraGeometry g = centred_camera(w, h, pitch_deg);
    g.height_mm = height_mm;
    return g;
}

// The default scene on a w x h sensor with the principal point at its centre
// (focal length and everything else as SceneSpec has them).
inline vision::SceneSpec centred_scene(int w, int h) {
    vision::SceneSpec s;
    s.camera.width = w;
    s.camera.height = h;
    s.camera.cx = (w - 1) / 2.0;
    s.camera.cy = (h - 1) / 2.0;
    return s;
}

// No calibration-line wear, rust, scratches, nicks, glare or flame: what is
// left is the lines, the plate texture and the noise.
inline void remove_distractors(vision::SceneSpec& s) {
    s.calibration_wear = 0;
    s.rust = 0;
    s.scratches = 0;
    s.nicks = 0;
    s.glare = 0;
    s.flame = 0;
}

// A detector for the scene: its camera, and its line spacing as the prior.
inline vision::DetectorConfig detector_config_for(const vision::SceneSpec& s) {
    vision::DetectorConfig c;
    c.camera = s.camera;
    c.line_spacing_mm = s.line_spacing_mm;
    return c;
}

}  // namespace seamtrack::test
