// The options of `seamtrack synth` (a synthetic dataset from the scene generator), in
// one table that the command (tools/synth_command.cpp) and the tests that rebuild a
// sweep sequence's scene from its `synth` arguments (tests/support/sweep_scenes.hpp)
// both use, so a scene is described one way wherever it is written down.
#pragma once

#include <string>

#include <CLI/CLI.hpp>

#include "service/eval/synth.hpp"

namespace seamtrack::eval {

// `seamtrack synth`'s arguments as parsed, before the defaults that depend on others.
struct SynthArgs {
    std::string outdir;
    SynthOptions opt;
    std::string groove = "engraved";
    double focal = 0;         // 0 = 1700 px scaled by width / 640 (the samples' field of view)
    double cx = -1, cy = -1;  // <0 = image centre
    bool calibration_dark = false;
    bool no_lines = false;
};

// Every option of `seamtrack synth` on `sy`, parsed into `a` (which must outlive the parse).
void add_synth_options(CLI::App& sy, SynthArgs& a);

// The options with the defaults that depend on others filled in: the camera's focal
// length and principal point, the groove style, the calibration line's polarity, and
// whether the lines are drawn.
SynthOptions resolve_synth_args(const SynthArgs& a);

// The same from an argument string without the command and OUTDIR ("--width 768 --seed 5
// ..."), as the `synth` field of `seamtrack sweep --per-sequence` has them after
// "seamtrack synth OUTDIR". Throws std::invalid_argument naming a bad or unknown option.
SynthOptions parse_synth_args(const std::string& args);

}  // namespace seamtrack::eval
