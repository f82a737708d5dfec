// Writes a synthetic sequence from vision::SceneGenerator in the dataset
// format (meta.json, truth.csv, frames/), so eval can be run on any scene mix.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>

#include "sim/scene_generator.hpp"

namespace seamtrack::eval {

struct SynthOptions {
    vision::SceneSpec spec;   // camera.width/height = frame size
    int frames = 60;
    std::uint64_t seed = 1;
    double fps = 25;
    int row_step = 4;         // truth rows 0, step, 2 step, ... < height
    std::string name;         // default: OUTDIR's folder name
    std::string description;
    bool force = false;       // allow a non-empty OUTDIR (old frames/*.png are removed)
    // meta.json's line_spacing_mm (the detector's prior); 0 = the rendered spec.line_spacing_mm.
    // Set it to render a spacing that departs from the prior.
    double prior_spacing_mm = 0;
    // From this frame on, the plate without its lines (the same plate, light and motion), as
    // past a plate's edge; -1 = the lines on every frame (spec.lines_visible still applies).
    int lines_end = -1;
};

// Throws std::invalid_argument for bad options, std::runtime_error on I/O failure.
void write_synth_dataset(const std::filesystem::path& outdir, const SynthOptions& opt);

}  // namespace seamtrack::eval
