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

// Sweep sequence 53 of seed 2 (a seed the engine was not tuned on): two pairs, each with one
// line sure, on an over-exposed plate (gain 1.8, glare 0.87, vignetting 0.85). Its `synth`
// options, for the detector's and the tracker's tests of that case.
inline constexpr const char* kSeed2Sequence53 =
    "--seed 9323605631686908825 --width 768 --height 576 --focal 1873.798451 --cx 383.5 "
    "--cy 287.5 --camera-height 280.4225702 --pitch 1.010398851 --spacing 34.65109661 "
    "--prior-spacing 33.61759987 --calibration-x -15.95413774 --heading -4.317014409 "
    "--curvature 0 --drift 0.2617148629 --travel 3.874613209 --groove engraved "
    "--calibration-dark --wear 0.448290694 --rust 0.4485292576 --scratches 0.5011684321 "
    "--scratches-parallel 0.35 --glare 0.8683828828 --flame 0 --noise 6.118017723 "
    "--texture 0.6126545194 --nicks 0.3294720701 --blur 0.9862629577 --plate-level 116.9748094 "
    "--calibration-width 0.6720206108 --calibration-contrast 43.1553207 "
    "--groove-width 0.9430654421 --groove-contrast 55.49679587 --bevel-width 5.522028937 "
    "--kerf 1.940689359 --bevel-contrast 44.44595747 --bevel-sign -1 --exposure 1.8 "
    "--vignetting 0.8493002571 --grinding 0 --motion-blur 2.606704384 --lateral-osc 0 "
    "--lateral-osc-period 20 --lateral-osc-phase 0";

}  // namespace seamtrack::test
