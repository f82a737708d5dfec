#include "service/eval/synth_cli.hpp"

#include <stdexcept>

namespace seamtrack::eval {

void add_synth_options(CLI::App& sy, SynthArgs& a) {
    auto& spec = a.opt.spec;
    sy.add_option("--frames", a.opt.frames, "number of frames")->check(CLI::Range(1, 1000000));
    sy.add_option("--seed", a.opt.seed, "scene seed");
    sy.add_option("--width", spec.camera.width, "frame width px")->check(CLI::Range(16, 8192));
    sy.add_option("--height", spec.camera.height, "frame height px")->check(CLI::Range(16, 8192));
    sy.add_option("--focal", a.focal, "focal length px (default 1700 * width / 640)");
    sy.add_option("--cx", a.cx, "principal point x (default image centre)");
    sy.add_option("--cy", a.cy, "principal point y (default image centre)");
    sy.add_option("--camera-height", spec.camera.height_mm, "lens to plate, mm");
    sy.add_option("--pitch", spec.camera.pitch_deg, "camera pitch, degrees");
    sy.add_option("--fps", a.opt.fps, "nominal frame rate");
    sy.add_option("--spacing", spec.line_spacing_mm, "calibration -> groove spacing on the plate, mm");
    sy.add_option("--calibration-x", spec.calibration_x_mm, "lateral calibration line position at Z=0, mm");
    sy.add_option("--heading", spec.heading_deg, "path heading vs travel, degrees");
    sy.add_option("--curvature", spec.curvature_per_m, "path curvature, 1/m");
    sy.add_option("--drift", spec.drift_mm_per_frame, "lateral drift per frame, mm");
    sy.add_option("--travel", spec.travel_mm_per_frame, "travel per frame, mm");
    sy.add_option("--groove", a.groove, "engraved | bevel")->check(CLI::IsMember({"engraved", "bevel"}));
    sy.add_flag("--calibration-dark", a.calibration_dark, "scribed line darker than the plate");
    sy.add_option("--wear", spec.calibration_wear, "0..1 share of the calibration line worn away");
    sy.add_option("--rust", spec.rust, "0..1 rust");
    sy.add_option("--scratches", spec.scratches, "0..1 scratch density");
    sy.add_option("--glare", spec.glare, "0..1 glare strength");
    sy.add_option("--flame", spec.flame, "0..1 flame glare and sparks");
    sy.add_option("--noise", spec.noise_sigma, "sensor noise sigma, grey levels");
    sy.add_option("--texture", spec.texture, "0..1 plate texture strength");
    sy.add_option("--nicks", spec.nicks, "0..1 density of small dark spots");
    sy.add_option("--blur", spec.blur_px, "optics blur sigma, px (<= 0: none)");
    sy.add_option("--plate-level", spec.plate_level, "mean plate grey (<0: from the seed)");
    sy.add_option("--calibration-width", spec.calibration_width_mm, "calibration line width, mm (<0: from the seed)");
    sy.add_option("--calibration-contrast", spec.calibration_contrast,
                  "calibration line contrast, grey (<0: from the seed)");
    sy.add_option("--groove-width", spec.groove_width_mm, "engraved groove width, mm (<0: from the seed)");
    sy.add_option("--groove-contrast", spec.groove_contrast, "engraved groove contrast, grey (<0: from the seed)");
    sy.add_option("--bevel-width", spec.bevel_width_mm, "bevel band width, mm (<0: from the seed)");
    sy.add_option("--kerf", spec.gap_width_mm, "dark gap beside the bevel, mm (<0: from the seed)");
    sy.add_option("--bevel-contrast", spec.bevel_contrast, "step at the bevel edge, grey (<0: from the seed)");
    sy.add_option("--bevel-sign", spec.bevel_sign, "bevel brighter (1) or darker (-1) than the plate, 0: from the seed")
        ->check(CLI::Range(-1, 1));
    sy.add_option("--exposure", spec.exposure_gain, "gain on the scene radiance before noise and saturation")
        ->check(CLI::Range(0.0, 100.0));
    sy.add_option("--vignetting", spec.vignetting, "0..1 radial fall-off strength");
    sy.add_option("--grinding", spec.grinding, "0..1 grinding streaks (bands of fine parallel marks)");
    sy.add_option("--scratches-parallel", spec.scratches_parallel, "0..1 share of scratches nearly along the lines");
    sy.add_option("--motion-blur", spec.motion_blur_px, "motion blur along the image vertical, px");
    sy.add_option("--lateral-osc", spec.lateral_osc_mm, "amplitude of quick lateral corrections, mm");
    sy.add_option("--lateral-osc-period", spec.lateral_osc_period_frames, "their period, frames")
        ->check(CLI::PositiveNumber);
    sy.add_option("--lateral-osc-phase", spec.lateral_osc_phase_deg, "their phase, degrees");
    sy.add_option("--prior-spacing", a.opt.prior_spacing_mm,
                  "spacing written to meta.json as the prior, mm (default --spacing: rendered = prior)")
        ->check(CLI::PositiveNumber);
    sy.add_flag("--no-lines", a.no_lines, "plate without lines (negative frames)");
    sy.add_option("--lines-end", a.opt.lines_end,
                  "frame from which the plate is shown without its lines, as past a plate's edge (default: never)")
        ->check(CLI::Range(0, 100000000));
    sy.add_option("--row-step", a.opt.row_step, "truth row spacing, px")->check(CLI::Range(1, 8192));
    sy.add_option("--name", a.opt.name, "dataset name (default: OUTDIR's folder name)");
    sy.add_option("--description", a.opt.description, "free text for meta.json");
    sy.add_flag("--force", a.opt.force, "write into a non-empty OUTDIR");
}

SynthOptions resolve_synth_args(const SynthArgs& a) {
    SynthOptions o = a.opt;
    auto& cam = o.spec.camera;
    cam.focal_px = a.focal > 0 ? a.focal : 1700.0 * cam.width / 640.0;
    cam.cx = a.cx >= 0 ? a.cx : (cam.width - 1) / 2.0;
    cam.cy = a.cy >= 0 ? a.cy : (cam.height - 1) / 2.0;
    o.spec.groove = a.groove == "bevel" ? vision::GrooveStyle::kBevel : vision::GrooveStyle::kEngraved;
    o.spec.calibration_bright = !a.calibration_dark;
    o.spec.lines_visible = !a.no_lines;
    return o;
}

SynthOptions parse_synth_args(const std::string& args) {
    SynthArgs a;
    CLI::App app("synth options");
    add_synth_options(app, a);
    try {
        app.parse(args, false);
    } catch (const CLI::ParseError& e) {
        throw std::invalid_argument("synth options: " + std::string(e.what()));
    }
    return resolve_synth_args(a);
}

}  // namespace seamtrack::eval
