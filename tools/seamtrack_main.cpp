// seamtrack command-line tool.
//   seamtrack eval DATASET [--predictions FILE] [--mode detect|track] [--threads N] ...
//   seamtrack score DATASET PREDICTIONS [--tol PX] [--conf C]
//   seamtrack synth OUTDIR --frames N --seed S [scene options]
//   seamtrack sweep [--sequences N] [--frames F] [--seed S] [--ci] [--fit-confidence FILE] ...   (service/eval/sweep_cli.cpp)
//   seamtrack simcam [--config FILE] [--fps HZ]   the simulated GigE camera alone, until SIGINT/SIGTERM
//                    [--fault KINDS --fault-start-ms N --fault-period-ms N --fault-duration-ms N
//                     --fault-windows N --fault-loss-ratio R --fault-size WxH]   fault injection
// Exit status: 0 ok, 2 bad input (bad dataset, bad arguments), 1 other failure.
#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <functional>
#include <iostream>
#include <stdexcept>
#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <opencv2/core/utils/logger.hpp>

#include "dataset/dataset.hpp"
#include "service/config/service_config.hpp"
#include "service/daemon/daemon.hpp"
#include "service/eval/evaluator.hpp"
#include "service/eval/sweep_cli.hpp"
#include "service/eval/synth.hpp"
#include "service/sources/aravis_runtime.hpp"

#include <csignal>

namespace fs = std::filesystem;
using namespace seamtrack;

namespace {

constexpr int kExitBadInput = 2;
constexpr int kExitFailure = 1;

struct EvalArgs {
    std::string dataset;
    std::string predictions;
    bool no_predictions = false;
    std::string mode = "detect";
    int threads = 0;
    std::uint64_t seed = 1;
    int frames = 0;
    bool quiet = false;
};

struct SynthArgs {
    std::string outdir;
    eval::SynthOptions opt;
    std::string groove = "engraved";
    double focal = 0;  // 0 = 1700 px scaled by width / 640 (the samples' field of view)
    double cx = -1, cy = -1;  // <0 = image centre
    bool calibration_dark = false;
    bool no_lines = false;
};

// The default prediction file goes to the current directory: a name from
// meta.json must not be able to point anywhere else.
std::string safe_file_name(const std::string& name) {
    std::string out;
    for (char c : name) {
        const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '-' ||
                        c == '_' || (c == '.' && !out.empty());
        out += ok ? c : '_';
    }
    return out.empty() ? "dataset" : out;
}

int run_eval_cmd(const EvalArgs& a) {
    eval::EvalOptions opt;
    opt.mode = a.mode;
    opt.threads = a.threads;
    opt.seed = a.seed;
    if (a.frames > 0) opt.max_frames = a.frames;
    opt.progress = !a.quiet && ::isatty(STDERR_FILENO) == 1;

    const eval::EvalResult r = eval::run_eval(a.dataset, opt);
    nlohmann::json j = eval::summary_json(r);
    if (!a.no_predictions) {
        const fs::path out =
            a.predictions.empty() ? fs::path(safe_file_name(r.meta.name) + ".predictions.csv") : fs::path(a.predictions);
        eval::write_table(out, r.predictions);
        j["predictions"] = out.string();
    } else {
        j["predictions"] = nullptr;
    }
    // replace: a folder name that is not UTF-8 must not make dump() throw.
    std::cout << j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) << std::endl;
    return 0;
}

int run_synth_cmd(SynthArgs a) {
    auto& cam = a.opt.spec.camera;
    cam.focal_px = a.focal > 0 ? a.focal : 1700.0 * cam.width / 640.0;
    cam.cx = a.cx >= 0 ? a.cx : (cam.width - 1) / 2.0;
    cam.cy = a.cy >= 0 ? a.cy : (cam.height - 1) / 2.0;
    a.opt.spec.groove = a.groove == "bevel" ? vision::GrooveStyle::kBevel : vision::GrooveStyle::kEngraved;
    a.opt.spec.calibration_bright = !a.calibration_dark;
    a.opt.spec.lines_visible = !a.no_lines;
    eval::write_synth_dataset(a.outdir, a.opt);
    nlohmann::json j{{"dataset", a.outdir}, {"frames", a.opt.frames}, {"width", cam.width}, {"height", cam.height}};
    std::cout << j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) << std::endl;
    return 0;
}

}  // namespace

int main(int argc, char** argv) {
    // Our errors name the file; OpenCV's own decoder warnings would add stray stderr lines.
    cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_SILENT);

    CLI::App app{"seamtrack: calibration/groove line detection for the plate-cutting robot"};
    app.require_subcommand(1);

    EvalArgs ea;
    auto* ev = app.add_subcommand("eval", "Run the engine over a dataset (tests/data/datasets/FORMAT.md), write "
                                          "predictions, print one JSON line of scores (score.py semantics)");
    ev->add_option("DATASET", ea.dataset, "dataset folder (meta.json, truth.csv, frames/)")->required();
    ev->add_option("--predictions", ea.predictions,
                   "prediction CSV to write (default: ./<dataset name>.predictions.csv)");
    ev->add_flag("--no-predictions", ea.no_predictions, "score in memory only, write no prediction file");
    ev->add_option("--mode", ea.mode, "detect (detection alone on every frame) | track (particle-filter tracking)")
        ->check(CLI::IsMember({"detect", "track"}));
    ev->add_option("--threads", ea.threads, "cores the engine and OpenCV may use (0 = all)")
        ->check(CLI::Range(0, 1024));
    ev->add_option("--seed", ea.seed, "detector seed (default 1)");
    ev->add_option("--frames", ea.frames,
                   "evaluate only the first N frames; scores then cover those frames only")
        ->check(CLI::Range(1, 100000000));
    ev->add_flag("--quiet", ea.quiet, "no progress counter or notes on stderr");

    SynthArgs sa;
    auto& spec = sa.opt.spec;
    auto* sy = app.add_subcommand("synth", "Write a synthetic dataset from the scene generator");
    sy->add_option("OUTDIR", sa.outdir, "output folder (created; must be empty unless --force)")->required();
    sy->add_option("--frames", sa.opt.frames, "number of frames")->check(CLI::Range(1, 1000000));
    sy->add_option("--seed", sa.opt.seed, "scene seed");
    sy->add_option("--width", spec.camera.width, "frame width px")->check(CLI::Range(16, 8192));
    sy->add_option("--height", spec.camera.height, "frame height px")->check(CLI::Range(16, 8192));
    sy->add_option("--focal", sa.focal, "focal length px (default 1700 * width / 640)");
    sy->add_option("--cx", sa.cx, "principal point x (default image centre)");
    sy->add_option("--cy", sa.cy, "principal point y (default image centre)");
    sy->add_option("--camera-height", spec.camera.height_mm, "lens to plate, mm");
    sy->add_option("--pitch", spec.camera.pitch_deg, "camera pitch, degrees");
    sy->add_option("--fps", sa.opt.fps, "nominal frame rate");
    sy->add_option("--spacing", spec.line_spacing_mm, "calibration -> groove spacing on the plate, mm");
    sy->add_option("--calibration-x", spec.calibration_x_mm, "lateral calibration line position at Z=0, mm");
    sy->add_option("--heading", spec.heading_deg, "path heading vs travel, degrees");
    sy->add_option("--curvature", spec.curvature_per_m, "path curvature, 1/m");
    sy->add_option("--drift", spec.drift_mm_per_frame, "lateral drift per frame, mm");
    sy->add_option("--travel", spec.travel_mm_per_frame, "travel per frame, mm");
    sy->add_option("--groove", sa.groove, "engraved | bevel")->check(CLI::IsMember({"engraved", "bevel"}));
    sy->add_flag("--calibration-dark", sa.calibration_dark, "scribed line darker than the plate");
    sy->add_option("--wear", spec.calibration_wear, "0..1 share of the calibration line worn away");
    sy->add_option("--rust", spec.rust, "0..1 rust");
    sy->add_option("--scratches", spec.scratches, "0..1 scratch density");
    sy->add_option("--glare", spec.glare, "0..1 glare strength");
    sy->add_option("--flame", spec.flame, "0..1 flame glare and sparks");
    sy->add_option("--noise", spec.noise_sigma, "sensor noise sigma, grey levels");
    sy->add_option("--texture", spec.texture, "0..1 plate texture strength");
    sy->add_option("--nicks", spec.nicks, "0..1 density of small dark spots");
    sy->add_option("--blur", spec.blur_px, "optics blur sigma, px (<= 0: none)");
    sy->add_option("--plate-level", spec.plate_level, "mean plate grey (<0: from the seed)");
    sy->add_option("--calibration-width", spec.calibration_width_mm, "calibration line width, mm (<0: from the seed)");
    sy->add_option("--calibration-contrast", spec.calibration_contrast, "calibration line contrast, grey (<0: from the seed)");
    sy->add_option("--groove-width", spec.groove_width_mm, "engraved groove width, mm (<0: from the seed)");
    sy->add_option("--groove-contrast", spec.groove_contrast, "engraved groove contrast, grey (<0: from the seed)");
    sy->add_option("--bevel-width", spec.bevel_width_mm, "bevel band width, mm (<0: from the seed)");
    sy->add_option("--kerf", spec.gap_width_mm, "dark gap beside the bevel, mm (<0: from the seed)");
    sy->add_option("--bevel-contrast", spec.bevel_contrast, "step at the bevel edge, grey (<0: from the seed)");
    sy->add_option("--bevel-sign", spec.bevel_sign, "bevel brighter (1) or darker (-1) than the plate, 0: from the seed")
        ->check(CLI::Range(-1, 1));
    sy->add_option("--exposure", spec.exposure_gain, "gain on the scene radiance before noise and saturation")
        ->check(CLI::Range(0.0, 100.0));
    sy->add_option("--vignetting", spec.vignetting, "0..1 radial fall-off strength");
    sy->add_option("--grinding", spec.grinding, "0..1 grinding streaks (bands of fine parallel marks)");
    sy->add_option("--scratches-parallel", spec.scratches_parallel, "0..1 share of scratches nearly along the lines");
    sy->add_option("--motion-blur", spec.motion_blur_px, "motion blur along the image vertical, px");
    sy->add_option("--lateral-osc", spec.lateral_osc_mm, "amplitude of quick lateral corrections, mm");
    sy->add_option("--lateral-osc-period", spec.lateral_osc_period_frames, "their period, frames")
        ->check(CLI::PositiveNumber);
    sy->add_option("--lateral-osc-phase", spec.lateral_osc_phase_deg, "their phase, degrees");
    sy->add_option("--prior-spacing", sa.opt.prior_spacing_mm,
                   "spacing written to meta.json as the prior, mm (default --spacing: rendered = prior)")
        ->check(CLI::PositiveNumber);
    sy->add_flag("--no-lines", sa.no_lines, "plate without lines (negative frames)");
    sy->add_option("--row-step", sa.opt.row_step, "truth row spacing, px")->check(CLI::Range(1, 8192));
    sy->add_option("--name", sa.opt.name, "dataset name (default: OUTDIR's folder name)");
    sy->add_option("--description", sa.opt.description, "free text for meta.json");
    sy->add_flag("--force", sa.opt.force, "write into a non-empty OUTDIR");

    std::string sc_dataset, sc_pred;
    double sc_tol = 0, sc_conf = 0.5;
    auto* sc = app.add_subcommand("score", "Score a prediction CSV against DATASET/truth.csv (same output as score.py)");
    sc->add_option("DATASET", sc_dataset, "dataset folder")->required();
    sc->add_option("PREDICTIONS", sc_pred, "prediction CSV")->required();
    sc->add_option("--tol", sc_tol, "px (default 2 px per 768 px of width)")->check(CLI::PositiveNumber);
    sc->add_option("--conf", sc_conf, "confidence at which a result counts as asserted");

    std::string sm_config;
    double sm_fps = -1;
    auto* sm = app.add_subcommand(
        "simcam",
        "Serve seamtrackd's simulated GigE camera alone, as a separate camera process on its "
        "simulation.interface_address (for seamtrackd --camera 127.0.0.1 or any GigE Vision client); "
        "runs until SIGINT/SIGTERM");
    sm->add_option("--config", sm_config, "seamtrackd YAML file: its simulation and geometry sections");
    sm->add_option("--fps", sm_fps, "frame rate (default simulation.frame_rate_hz)")->check(CLI::Range(0.1, 1000.0));
    std::string sm_fault, sm_fault_size;
    service::FaultInjection sm_fi;
    int sm_fault_start_ms = static_cast<int>(sm_fi.start.count());
    int sm_fault_period_ms = static_cast<int>(sm_fi.period.count());
    int sm_fault_duration_ms = static_cast<int>(sm_fi.duration.count());
    sm->add_option("--fault", sm_fault,
                   "inject camera faults, one kind per window, cycled: wrong-size | wrong-format | incomplete | "
                   "noise | black | saturated | truncated | corrupt (the last four) | mixed (all), or a "
                   "comma-separated list");
    sm->add_option("--fault-start-ms", sm_fault_start_ms, "from serving to the first fault window (default 3000)")
        ->check(CLI::Range(0, 86400000));
    sm->add_option("--fault-period-ms", sm_fault_period_ms, "from one window's start to the next (default 3000)")
        ->check(CLI::Range(1, 86400000));
    sm->add_option("--fault-duration-ms", sm_fault_duration_ms, "length of each fault window (default 1000)")
        ->check(CLI::Range(1, 86400000));
    sm->add_option("--fault-windows", sm_fi.windows, "number of fault windows, 0 = unlimited (default)")
        ->check(CLI::Range(0, 1000000));
    sm->add_option("--fault-loss-ratio", sm_fi.loss_ratio,
                   "incomplete: share of GVSP packets the camera does not send (default 0.05)")
        ->check(CLI::Range(0.000001, 1.0));
    sm->add_option("--fault-size", sm_fault_size, "wrong-size: the ROI the camera switches to, WxH (default 512x512)");

    std::function<int()> sweep_run;
    auto* sw = eval::add_sweep_subcommand(app, sweep_run);

    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        const int rc = app.exit(e);  // prints help or the parse error
        return rc == 0 ? 0 : kExitBadInput;
    }

    const char* cmd = ev->parsed()   ? "seamtrack eval"
                      : sy->parsed() ? "seamtrack synth"
                      : sm->parsed() ? "seamtrack simcam"
                      : sw->parsed() ? "seamtrack sweep"
                                     : "seamtrack score";
    try {
        if (ev->parsed()) return run_eval_cmd(ea);
        if (sc->parsed()) {
            // Unlike eval, scores every truth frame, exactly as score.py does.
            const eval::DatasetMeta meta = eval::load_meta(sc_dataset);
            const eval::SeamTable truth = eval::load_truth(sc_dataset, meta);
            const eval::SeamTable pred = eval::read_table(sc_pred);
            eval::ScoreOptions so;
            if (sc_tol > 0) so.tol_px = sc_tol;
            so.conf = sc_conf;
            const auto s = eval::score(truth, pred, meta.width, meta.mm_per_px_at_ref, so);
            std::cout << eval::to_json(s).dump() << std::endl;
            return 0;
        }
        if (sy->parsed()) return run_synth_cmd(sa);
        if (sw->parsed()) return sweep_run();
        if (sm->parsed()) {
            service::ServiceConfig cfg;
            try {
                if (!sm_config.empty()) cfg = service::load_config_file(sm_config);
                if (sm_fps > 0) cfg.simulation.frame_rate_hz = sm_fps;
                service::validate(cfg);
            } catch (const service::ConfigError& e) {
                std::cerr << "seamtrack simcam: error: " << e.what() << "\n";
                return kExitBadInput;
            }
            service::SimulatedCameraConfig sim_cfg = service::make_simulated_camera_config(cfg);
            if (!sm_fault.empty()) {
                const auto kinds = service::parse_camera_faults(sm_fault);
                if (!kinds) {
                    std::cerr << "seamtrack simcam: error: --fault: unknown fault '" << sm_fault << "'\n";
                    return kExitBadInput;
                }
                sm_fi.kinds = *kinds;
                sm_fi.start = std::chrono::milliseconds(sm_fault_start_ms);
                sm_fi.period = std::chrono::milliseconds(sm_fault_period_ms);
                sm_fi.duration = std::chrono::milliseconds(sm_fault_duration_ms);
                if (!sm_fault_size.empty()) {
                    int w = 0, h = 0;
                    char x = 0, extra = 0;
                    if (std::sscanf(sm_fault_size.c_str(), "%d%c%d%c", &w, &x, &h, &extra) != 3 || x != 'x') {
                        std::cerr << "seamtrack simcam: error: --fault-size: expected WxH, got '" << sm_fault_size
                                  << "'\n";
                        return kExitBadInput;
                    }
                    sm_fi.wrong_width = w;
                    sm_fi.wrong_height = h;
                }
                if (const std::string why = sm_fi.invalid_reason(cfg.geometry.width, cfg.geometry.height);
                    !why.empty()) {
                    std::cerr << "seamtrack simcam: error: " << why << "\n";
                    return kExitBadInput;
                }
                sim_cfg.faults = sm_fi;
            }
            // Signals taken by this thread only: blocked before the camera's threads exist.
            sigset_t stop_signals;
            sigemptyset(&stop_signals);
            sigaddset(&stop_signals, SIGINT);
            sigaddset(&stop_signals, SIGTERM);
            pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);
            int rc = 0;
            {
                service::SimulatedCameraSource camera(sim_cfg);
                try {
                    camera.serve();
                } catch (const std::exception& e) {
                    std::cerr << "seamtrack simcam: cannot serve: " << e.what() << "\n";
                    rc = kExitFailure;
                }
                if (rc == 0) {
                    std::cout << "seamtrack simcam: serving " << cfg.simulation.serial << " on "
                              << cfg.simulation.interface_address << " (" << cfg.geometry.width << "x"
                              << cfg.geometry.height << " at " << cfg.simulation.frame_rate_hz << " fps)" << std::endl;
                    int sig = 0;
                    sigwait(&stop_signals, &sig);
                    camera.stop();
                }
            }
            service::aravis_shutdown_at_exit();
            return rc;
        }
        return kExitBadInput;
    } catch (const eval::DatasetError& e) {
        std::cerr << cmd << ": error: " << e.what() << "\n";
        return kExitBadInput;
    } catch (const std::invalid_argument& e) {
        std::cerr << cmd << ": error: " << e.what() << "\n";
        return kExitBadInput;
    } catch (const std::exception& e) {
        std::cerr << cmd << ": failure: " << e.what() << "\n";
        return kExitFailure;
    } catch (...) {
        std::cerr << cmd << ": failure: unknown exception\n";
        return kExitFailure;
    }
}
