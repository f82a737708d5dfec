// seamtrack synth OUTDIR --frames N --seed S [scene options]: a synthetic
// dataset with exact truth from the scene generator (service/eval/synth.hpp).
#include <iostream>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "service/eval/synth.hpp"
#include "service/eval/synth_cli.hpp"
#include "sim/scene_generator.hpp"
#include "tools/command.hpp"

namespace seamtrack::tools {

namespace {

int run_synth(const eval::SynthArgs& a) {
    const eval::SynthOptions opt = eval::resolve_synth_args(a);
    eval::write_synth_dataset(a.outdir, opt);
    const auto& cam = opt.spec.camera;
    nlohmann::json j{{"dataset", a.outdir}, {"frames", opt.frames}, {"width", cam.width}, {"height", cam.height}};
    std::cout << j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) << std::endl;
    return 0;
}

}  // namespace

Command add_synth_command(CLI::App& app) {
    auto a = std::make_shared<eval::SynthArgs>();
    auto* sy = app.add_subcommand("synth", "Write a synthetic dataset from the scene generator");
    sy->add_option("OUTDIR", a->outdir, "output folder (created; must be empty unless --force)")->required();
    eval::add_synth_options(*sy, *a);  // service/eval/synth_cli.hpp: one table for the command and the tests
    return {sy, "seamtrack synth", [a] { return run_synth(*a); }};
}

}  // namespace seamtrack::tools
