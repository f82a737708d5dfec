// seamtrack simcam [--config FILE] [--fps HZ] [--fault KINDS ...] [--images DIR]:
// seamtrackd's simulated GigE camera alone, as its own camera process, until
// SIGINT/SIGTERM; --images serves a folder's images instead of plate scenes.
#include <pthread.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "service/config/service_config.hpp"
#include "service/daemon/daemon.hpp"
#include "service/sources/aravis_runtime.hpp"
#include "service/sources/simulated_camera.hpp"
#include "tools/command.hpp"

namespace seamtrack::tools {

namespace {

struct SimcamArgs {
    std::string config;
    double fps = -1;
    std::string fault, fault_size;
    std::string images;  // a folder of frames to serve instead of rendered scenes
    service::FaultInjection fi;
    int fault_start_ms = static_cast<int>(fi.start.count());
    int fault_period_ms = static_cast<int>(fi.period.count());
    int fault_duration_ms = static_cast<int>(fi.duration.count());
};

// The --fault options as a FaultInjection for a scene of cfg's size; nullopt
// after reporting why they are not usable.
std::optional<service::FaultInjection> fault_injection(const SimcamArgs& a, const service::ServiceConfig& cfg) {
    service::FaultInjection fi = a.fi;
    const auto kinds = service::parse_camera_faults(a.fault);
    if (!kinds) {
        std::cerr << "seamtrack simcam: error: --fault: unknown fault '" << a.fault << "'\n";
        return std::nullopt;
    }
    fi.kinds = *kinds;
    fi.start = std::chrono::milliseconds(a.fault_start_ms);
    fi.period = std::chrono::milliseconds(a.fault_period_ms);
    fi.duration = std::chrono::milliseconds(a.fault_duration_ms);
    if (!a.fault_size.empty()) {
        int w = 0, h = 0;
        char x = 0, extra = 0;
        if (std::sscanf(a.fault_size.c_str(), "%d%c%d%c", &w, &x, &h, &extra) != 3 || x != 'x') {
            std::cerr << "seamtrack simcam: error: --fault-size: expected WxH, got '" << a.fault_size << "'\n";
            return std::nullopt;
        }
        fi.wrong_width = w;
        fi.wrong_height = h;
    }
    if (const std::string why = fi.invalid_reason(cfg.geometry.width, cfg.geometry.height); !why.empty()) {
        std::cerr << "seamtrack simcam: error: " << why << "\n";
        return std::nullopt;
    }
    return fi;
}

// The images of `dir` (png, jpg, bmp, tif, pgm; sorted by name) as 8-bit grey
// frames of cfg's geometry size; nullopt after reporting why not.
std::optional<std::vector<cv::Mat>> load_images(const std::string& dir, const service::ServiceConfig& cfg) {
    namespace fs = std::filesystem;
    std::error_code ec;
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(dir, ec)) {
        std::string ext = e.path().extension().string();
        std::transform(ext.begin(), ext.end(), ext.begin(),
                       [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
        if (e.is_regular_file() && (ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".bmp" ||
                                    ext == ".tif" || ext == ".tiff" || ext == ".pgm"))
            files.push_back(e.path());
    }
    if (ec || files.empty()) {
        std::cerr << "seamtrack simcam: error: --images: no images in folder " << dir
                  << (ec ? " (" + ec.message() + ")" : std::string()) << "\n";
        return std::nullopt;
    }
    std::sort(files.begin(), files.end());
    std::vector<cv::Mat> out;
    for (const fs::path& f : files) {
        cv::Mat g = cv::imread(f.string(), cv::IMREAD_GRAYSCALE);
        if (g.empty() || g.cols != cfg.geometry.width || g.rows != cfg.geometry.height) {
            std::cerr << "seamtrack simcam: error: --images: " << f.string()
                      << (g.empty() ? std::string(" cannot be read")
                                    : " is " + std::to_string(g.cols) + "x" + std::to_string(g.rows))
                      << ", the camera serves " << cfg.geometry.width << "x" << cfg.geometry.height
                      << " (geometry.width x height)\n";
            return std::nullopt;
        }
        out.push_back(std::move(g));
    }
    return out;
}

// Serves the camera until SIGINT or SIGTERM; the exit status.
int serve_until_stopped(const service::ServiceConfig& cfg, const service::SimulatedCameraConfig& sim_cfg) {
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

int run_simcam(const SimcamArgs& a) {
    service::ServiceConfig cfg;
    try {
        if (!a.config.empty()) cfg = service::load_config_file(a.config);
        if (a.fps > 0) cfg.simulation.frame_rate_hz = a.fps;
        service::validate(cfg);
    } catch (const service::ConfigError& e) {
        std::cerr << "seamtrack simcam: error: " << e.what() << "\n";
        return kExitBadInput;
    }
    service::SimulatedCameraConfig sim_cfg = service::make_simulated_camera_config(cfg);
    if (!a.images.empty()) {
        std::optional<std::vector<cv::Mat>> images = load_images(a.images, cfg);
        if (!images) return kExitBadInput;
        sim_cfg.images = std::move(*images);
    }
    if (!a.fault.empty()) {
        const std::optional<service::FaultInjection> fi = fault_injection(a, cfg);
        if (!fi) return kExitBadInput;
        sim_cfg.faults = *fi;
    }
    return serve_until_stopped(cfg, sim_cfg);
}

}  // namespace

Command add_simcam_command(CLI::App& app) {
    auto a = std::make_shared<SimcamArgs>();
    auto* sm = app.add_subcommand(
        "simcam",
        "Serve seamtrackd's simulated GigE camera alone, as a separate camera process on its "
        "simulation.interface_address (for seamtrackd --camera 127.0.0.1 or any GigE Vision client); "
        "runs until SIGINT/SIGTERM");
    sm->add_option("--config", a->config, "seamtrackd YAML file: its simulation and geometry sections");
    sm->add_option("--fps", a->fps, "frame rate (default simulation.frame_rate_hz)")->check(CLI::Range(0.1, 1000.0));
    sm->add_option("--fault", a->fault,
                   "inject camera faults, one kind per window, cycled: wrong-size | wrong-format | incomplete | "
                   "noise | black | saturated | truncated | corrupt (the last four) | mixed (all), or a "
                   "comma-separated list");
    sm->add_option("--fault-start-ms", a->fault_start_ms, "from serving to the first fault window (default 3000)")
        ->check(CLI::Range(0, 86400000));
    sm->add_option("--fault-period-ms", a->fault_period_ms, "from one window's start to the next (default 3000)")
        ->check(CLI::Range(1, 86400000));
    sm->add_option("--fault-duration-ms", a->fault_duration_ms, "length of each fault window (default 1000)")
        ->check(CLI::Range(1, 86400000));
    sm->add_option("--fault-windows", a->fi.windows, "number of fault windows, 0 = unlimited (default)")
        ->check(CLI::Range(0, 1000000));
    sm->add_option("--fault-loss-ratio", a->fi.loss_ratio,
                   "incomplete: share of GVSP packets the camera does not send (default 0.05)")
        ->check(CLI::Range(0.000001, 1.0));
    sm->add_option("--fault-size", a->fault_size, "wrong-size: the ROI the camera switches to, WxH (default 512x512)");
    sm->add_option("--images", a->images,
                   "serve this folder's images (sorted by name, in a loop, one per frame; each of geometry's size) "
                   "instead of plate scenes, e.g. checkerboard views for seamtrack calibrate --grab");
    return {sm, "seamtrack simcam", [a] { return run_simcam(*a); }};
}

}  // namespace seamtrack::tools
