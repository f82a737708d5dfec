// A sweep sequence's scene rebuilt from its `seamtrack synth` options: the `synth` field
// that `seamtrack sweep --per-sequence FILE` writes for each sequence, less
// "seamtrack synth OUTDIR". Parsed by the command's own option table
// (service/eval/synth_cli.hpp), so a regression test names the sequence it came from in
// one string instead of forty assignments.
#pragma once

#include <cstdint>
#include <string>

#include "service/eval/synth_cli.hpp"
#include "sim/scene_generator.hpp"
#include "tests/support/vision_scenes.hpp"
#include "vision/groove_detector.hpp"

namespace seamtrack::test {

struct SweepScene {
    vision::SceneSpec spec;      // as rendered (spec.line_spacing_mm is the plate's spacing)
    std::uint64_t seed = 1;      // SceneGenerator's
    vision::DetectorConfig detector;  // the scene's camera, and the sweep's prior spacing
};

// Throws std::invalid_argument for an option `seamtrack synth` does not take.
inline SweepScene sweep_scene(const std::string& synth_options) {
    const eval::SynthOptions o = eval::parse_synth_args(synth_options);
    SweepScene sc{o.spec, o.seed, detector_config_for(o.spec)};
    if (o.prior_spacing_mm > 0) sc.detector.line_spacing_mm = o.prior_spacing_mm;
    return sc;
}

}  // namespace seamtrack::test
