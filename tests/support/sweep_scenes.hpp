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

// Sweep sequence 23 of seed 3 (a seed the engine was not tuned on): a 6.2 mm bright bevel
// with a 3.9 mm kerf on an over-exposed plate (gain 1.39, glare 0.57), the bevel washed out
// white on most rows, so that its facing edge (the groove's truth) shows at a tenth of its
// far edge, bevel to kerf. Its `synth` options, for the detector's and the tracker's tests.
inline constexpr const char* kSeed3Sequence23 =
    "--seed 1699890835619159035 --width 768 --height 576 --focal 2134.210693 --cx 383.5 "
    "--cy 287.5 --camera-height 274.4951534 --pitch 12.16057331 --spacing 24.4738411 "
    "--prior-spacing 25.67838722 --calibration-x -18.1499728 --heading -3.47560225 "
    "--curvature 0 --drift 0.1824403877 --travel 3.358993262 --groove bevel --wear "
    "0.3350090525 --rust 0.1173030546 --scratches 0.2967904416 --scratches-parallel 0.35 "
    "--glare 0.5676875861 --flame 0 --noise 4.881465483 --texture 0.8315361963 --nicks "
    "0.5109183424 --blur 0.7889715009 --plate-level 88.70975889 --calibration-width "
    "0.9221171413 --calibration-contrast 50.4553431 --groove-width 0.4494768099 "
    "--groove-contrast 42.44831964 --bevel-width 6.190382386 --kerf 3.853468779 "
    "--bevel-contrast 34.44844324 --bevel-sign 1 --exposure 1.388835338 --vignetting "
    "0.1952409882 --grinding 0 --motion-blur 0 --lateral-osc 0 --lateral-osc-period 20 "
    "--lateral-osc-phase 0";

// Sweep sequence 289 of seed 3: 1024x768, an over-exposed plate (gain 1.37) under a glare
// and a flame, a scribed calibration line clipped white on nearly every row, an engraved
// groove beside it. Detection alone often takes the groove for the calibration line and puts
// the groove one spacing further, on plain plate with no pixel of its own. Its `synth` options.
inline constexpr const char* kSeed3Sequence289 =
    "--seed 11329987349225689451 --width 1024 --height 768 --focal 2816.499802 --cx 511.5 "
    "--cy 383.5 --camera-height 245.2960545 --pitch 0 --spacing 26.78246523 --prior-spacing "
    "26.82760951 --calibration-x -13.58958061 --heading 0 --curvature 0 --drift "
    "-0.003459722156 --travel 2.412565584 --groove engraved --wear 0.3686865567 --rust "
    "0.4372090606 --scratches 0.5003433131 --scratches-parallel 0.35 --glare 0.6782204426 "
    "--flame 0.6690082942 --noise 3.95364484 --texture 0.9693150028 --nicks 0.5222867402 "
    "--blur 0.4736383883 --plate-level 135.352617 --calibration-width 0.8989285527 "
    "--calibration-contrast 46.68670401 --groove-width 0.3110541032 --groove-contrast "
    "46.74050423 --bevel-width 2.586999888 --kerf 1.371205183 --bevel-contrast 49.25304086 "
    "--bevel-sign -1 --exposure 1.373329666 --vignetting 0 --grinding 0 --motion-blur "
    "4.26426237 --lateral-osc 0 --lateral-osc-period 20 --lateral-osc-phase 0";

// Sweep sequence 251 of seed 2: 1280x1024, a bevel groove 11 mm wide with a 4 mm kerf, the
// plate 14% wider than its prior spacing, grinding streaks parallel to the lines. A streak in
// front of the groove sits where the prior puts it, and the 1/4-level groove-complex step took
// it for the bevel's facing edge on every frame. Its `synth` options.
inline constexpr const char* kSeed2Sequence251 =
    "--seed 13757601382684972003 --width 1280 --height 1024 --focal 3243.288054 --cx 639.5 "
    "--cy 511.5 --camera-height 241.3507294 --pitch 0 --spacing 37.09560792 --prior-spacing "
    "32.54502485 --calibration-x -21.98156876 --heading 0 --curvature 0 --drift "
    "0.03133406316 --travel 3.335342149 --groove bevel --wear 0.09511308161 --rust "
    "0.1142146155 --scratches 0.121869266 --scratches-parallel 0.35 --glare 0.5933271856 "
    "--flame 0 --noise 4.322513118 --texture 0.7188729911 --nicks 0.3337850575 --blur "
    "0.632740292 --plate-level 114.6574294 --calibration-width 1.324470152 "
    "--calibration-contrast 53.24999466 --groove-width 0.7016138508 --groove-contrast "
    "79.55905448 --bevel-width 11.02092545 --kerf 4.179499752 --bevel-contrast 27.45132452 "
    "--bevel-sign -1 --exposure 1.042724052 --vignetting 0.9814737294 --grinding "
    "0.7837323763 --motion-blur 0 --lateral-osc 3.109420952 --lateral-osc-period "
    "18.37251445 --lateral-osc-phase 211.6684062";

}  // namespace seamtrack::test
