// seamtrack calibrate IMAGES_DIR_OR_FILES... --board COLSxROWS --square-mm S
//   [--plate-view IMAGE|N] [--write FILE] [--report DIR] [--max-rms PX] [--quiet]
// seamtrack calibrate --grab N [--config FILE] [--camera SOURCE] [--grab-interval-ms MS]
//   [--grab-timeout-ms MS] [--grab-dir DIR] --board COLSxROWS --square-mm S [the same options]
// seamtrack calibrate --print-board FILE.svg --board COLSxROWS --square-mm S
// The camera's intrinsics, lens distortion and pose above the plate from
// checkerboard views (service/calibration/camera_calibration.hpp), read from
// image files or grabbed from the camera seamtrackd is configured with (its
// config file and source factory, service/sources/frame_grabber.hpp; the frames
// are saved as PNG so the run can be repeated offline); prints one JSON line;
// refusals exit 2 with one line (docs/commissioning.md).
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <spdlog/spdlog.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "service/calibration/camera_calibration.hpp"
#include "service/config/service_config.hpp"
#include "service/daemon/daemon.hpp"
#include "service/sources/aravis_runtime.hpp"
#include "service/sources/frame_grabber.hpp"
#include "tools/command.hpp"

namespace seamtrack::tools {

namespace {

namespace fs = std::filesystem;

struct CalibrateArgs {
    std::vector<std::string> inputs;
    std::string board = "9x6";
    double square_mm = 0;
    std::string plate_view;  // "" = the first image; a file name or a number from 1
    std::string write;
    std::string report;
    std::string print_board;
    double max_rms = 1.0;
    bool quiet = false;
    // --grab N: the views from the configured camera instead of IMAGES.
    int grab = -1;       // -1: not given
    std::string config;  // seamtrackd's YAML file ("" = its defaults)
    std::string camera;  // overrides camera.source, as seamtrackd --camera
    int grab_interval_ms = 2000;
    int grab_timeout_ms = 5000;
    std::string grab_dir;                       // "" = seamtrack-grab-YYYYMMDD-HHMMSS in the current folder
    std::vector<const CLI::Option*> grab_only;  // the options that go with --grab
};

void parse_board(const std::string& text, service::CalibrationOptions& o) {
    const auto x = text.find_first_of("xX");
    try {
        if (x == std::string::npos) throw std::invalid_argument("");
        std::size_t used = 0;
        o.cols = std::stoi(text.substr(0, x), &used);
        if (used != x) throw std::invalid_argument("");
        o.rows = std::stoi(text.substr(x + 1), &used);
        if (used != text.size() - x - 1) throw std::invalid_argument("");
    } catch (const std::exception&) {
        throw std::invalid_argument("--board: expected COLSxROWS inner corners such as 9x6 (got \"" + text + "\")");
    }
    if (o.cols < 2 || o.rows < 2) throw std::invalid_argument("--board: at least 2x2 inner corners (got " + text + ")");
}

bool is_image(const fs::path& p) {
    std::string e = p.extension().string();
    std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    return e == ".png" || e == ".jpg" || e == ".jpeg" || e == ".bmp" || e == ".tif" || e == ".tiff" || e == ".pgm";
}

std::vector<service::CalibrationView> load_views(const std::vector<std::string>& inputs) {
    std::vector<fs::path> files;
    for (const std::string& in : inputs) {
        std::error_code ec;
        if (fs::is_directory(in, ec)) {
            std::vector<fs::path> here;
            for (const auto& e : fs::directory_iterator(in, ec))
                if (e.is_regular_file() && is_image(e.path())) here.push_back(e.path());
            std::sort(here.begin(), here.end());
            if (here.empty()) throw std::invalid_argument("no images (png, jpg, bmp, tif, pgm) in " + in);
            files.insert(files.end(), here.begin(), here.end());
        } else if (fs::exists(in, ec)) {
            files.emplace_back(in);
        } else {
            throw std::invalid_argument("no such file or folder: " + in);
        }
    }
    std::vector<service::CalibrationView> views;
    for (const fs::path& f : files) {
        cv::Mat g = cv::imread(f.string(), cv::IMREAD_GRAYSCALE);
        if (g.empty()) throw std::invalid_argument("cannot read image " + f.string());
        views.push_back({f.string(), g});
    }
    return views;
}

// --plate-view: one of `names` (the path or the file name), else its number from 1; "" = the first.
std::size_t plate_view_index(const std::vector<std::string>& names, const std::string& wanted, const char* what) {
    if (wanted.empty()) return 0;
    for (std::size_t i = 0; i < names.size(); ++i)
        if (names[i] == wanted || fs::path(names[i]).filename() == fs::path(wanted).filename()) return i;
    if (std::all_of(wanted.begin(), wanted.end(), [](unsigned char c) { return std::isdigit(c) != 0; }) &&
        wanted.size() < 6) {
        const std::size_t n = std::stoul(wanted);
        if (n >= 1 && n <= names.size()) return n - 1;
    }
    throw std::invalid_argument("--plate-view " + wanted + " is not one of the " + what +
                                " (a file name, or a number from 1 to " + std::to_string(names.size()) + ")");
}

std::vector<std::string> view_names(const std::vector<service::CalibrationView>& views) {
    std::vector<std::string> names;
    names.reserve(views.size());
    for (const service::CalibrationView& v : views) names.push_back(v.name);
    return names;
}

// --- --grab N: the views from the configured camera.

// seamtrackd's configuration as it would run: --config, then --camera, validated; a
// dataset folder's meta.json brings its geometry (frame size), as in the daemon.
service::ServiceConfig camera_config(const CalibrateArgs& a) {
    service::ServiceConfig cfg;
    try {
        if (!a.config.empty()) cfg = service::load_config_file(a.config);
        if (!a.camera.empty()) service::set_camera_source(cfg.camera, a.camera);
        service::validate(cfg);
    } catch (const service::ConfigError& e) {
        throw std::invalid_argument(e.what());
    }
    service::adopt_dataset_geometry(cfg);
    return cfg;
}

std::string default_grab_dir() {
    const std::time_t t = std::time(nullptr);
    std::tm tm{};
    localtime_r(&t, &tm);
    char buf[64];
    std::strftime(buf, sizeof buf, "seamtrack-grab-%Y%m%d-%H%M%S", &tm);
    return buf;
}

// The folder the grabbed frames go to is refused when it holds images already
// (running the tool on it again offline takes every image in it); it is made
// when the first frame arrives, so a camera that cannot be opened leaves nothing.
void check_grab_dir(const std::string& dir) {
    std::error_code ec;
    if (fs::exists(dir, ec) && !fs::is_directory(dir, ec))
        throw std::invalid_argument("--grab-dir " + dir + " is not a folder");
    for (const auto& e : fs::directory_iterator(dir, ec))
        if (e.is_regular_file() && is_image(e.path()))
            throw std::invalid_argument("--grab-dir " + dir + " already holds images (" + e.path().filename().string() +
                                        "): give a new or empty folder, so that it holds this run's frames only");
}

// DIR/grab_01.png ... (numbered from 1, zero-padded to N's digits, at least 2).
std::vector<std::string> grab_names(const std::string& dir, std::size_t n) {
    const std::size_t digits = std::max<std::size_t>(2, std::to_string(n).size());
    std::vector<std::string> names;
    names.reserve(n);
    for (std::size_t i = 1; i <= n; ++i) {
        const std::string number = std::to_string(i);
        std::string file = "grab_";
        file.append(digits - number.size(), '0');
        file += number;
        file += ".png";
        names.push_back((fs::path(dir) / file).string());
    }
    return names;
}

std::string seconds_text(int ms) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.1f s", ms / 1000.0);
    return buf;
}

// The progress line after frame `i` of `n` (0-based), saying what to do before the next.
std::string grab_progress(std::size_t i, std::size_t n, std::size_t plate, const std::string& name, int interval_ms) {
    std::string line = "[" + std::to_string(i + 1) + "/" + std::to_string(n) + "] grabbed " +
                       fs::path(name).filename().string() + (i == plate ? " (plate view)" : "");
    if (i + 1 == n) return line;
    if (i + 1 == plate) return line + "; lay the board flat, next in " + seconds_text(interval_ms);
    return line + "; move the board, next in " + seconds_text(interval_ms);
}

// Whatever way the grab ends: the source gone, then Aravis released (it is not used again).
struct GrabbingCamera {
    std::unique_ptr<service::FrameSource> source;
    GrabbingCamera() = default;
    GrabbingCamera(const GrabbingCamera&) = delete;
    GrabbingCamera& operator=(const GrabbingCamera&) = delete;
    ~GrabbingCamera() {
        source.reset();
        service::aravis_shutdown_at_exit();
    }
};

// N frames from the configured camera, each saved as PNG in the grab folder and
// named by that file; `plate` is resolved on the file names before grabbing.
std::vector<service::CalibrationView> grab_views(const CalibrateArgs& a, const service::CalibrationOptions& o,
                                                 bool show, std::string& dir, std::size_t& plate) {
    const auto n = static_cast<std::size_t>(a.grab);
    if (n < o.min_views)
        throw std::invalid_argument("--grab " + std::to_string(a.grab) + ": calibration needs at least " +
                                    std::to_string(o.min_views) +
                                    " views (better 10-15: the board flat on the plate, then at different tilts)");
    spdlog::set_level(spdlog::level::off);  // stdout is the JSON line; a refusal says what went wrong
    const service::ServiceConfig cfg = camera_config(a);
    dir = a.grab_dir.empty() ? default_grab_dir() : a.grab_dir;
    const std::vector<std::string> names = grab_names(dir, n);
    plate = plate_view_index(names, a.plate_view, "grabbed frames");
    check_grab_dir(dir);

    service::GrabOptions g;
    g.count = n;
    g.interval = std::chrono::milliseconds(a.grab_interval_ms);
    g.timeout = std::chrono::milliseconds(a.grab_timeout_ms);
    g.width = cfg.geometry.width;
    g.height = cfg.geometry.height;
    g.camera = cfg.camera.source;
    if (cfg.camera.kind == service::CameraKind::kGigE)
        g.open_hint = "(is it powered and reachable, and not held by a running seamtrackd? systemctl stop seamtrackd)";
    else if (cfg.camera.kind == service::CameraKind::kSimulated)
        g.open_hint = "(the built-in simulated camera serves on UDP 3956: is seamtrackd or seamtrack simcam running?)";
    g.size_hint = "(geometry.width x geometry.height: calibrate at the frame size the engine runs at)";
    g.on_frame = [&](std::size_t i, const service::Frame& f) {
        std::error_code ec;
        if (i == 0) fs::create_directories(dir, ec);
        if (ec) throw std::runtime_error("cannot create --grab-dir " + dir + ": " + ec.message());
        if (!cv::imwrite(names[i], f.gray)) throw std::runtime_error("cannot write " + names[i]);
        if (show) std::cerr << "\r\033[K" << grab_progress(i, n, plate, names[i], a.grab_interval_ms) << std::flush;
    };
    if (show)
        std::cerr << "seamtrack calibrate: " << n << " frames from camera " << g.camera << ", one every "
                  << seconds_text(a.grab_interval_ms) << ", saved in " << dir << "; frame " << plate + 1
                  << " is the plate view (the board lying flat on the plate)\n"
                  << "opening camera " << g.camera << " ..." << std::flush;
    std::vector<service::Frame> frames;
    {
        GrabbingCamera camera;
        try {
            camera.source = service::make_frame_source(cfg);
        } catch (const std::exception& e) {  // the configuration names no source that can exist
            if (show) std::cerr << "\r\033[K" << std::flush;
            throw std::invalid_argument("cannot open camera " + g.camera + ": " + e.what());
        }
        try {
            frames = service::grab_frames(*camera.source, g);
        } catch (...) {
            if (show) std::cerr << "\r\033[K" << std::flush;
            throw;
        }
    }
    if (show) std::cerr << "\r\033[Kgrabbed " << n << " frames into " << dir << "\n" << std::flush;
    std::vector<service::CalibrationView> views;
    views.reserve(n);
    for (std::size_t i = 0; i < n; ++i) views.push_back({names[i], std::move(frames[i].gray)});
    return views;
}

// The geometry block replaces the one in `file` (the rest, comments included,
// stays as it was), or is the whole file when there is none; the result must
// parse and validate as a configuration.
void write_geometry(const std::string& file, const vision::CameraGeometry& g) {
    service::ServiceConfig cfg;
    cfg.geometry = g;
    const std::string block = service::section_yaml(cfg, "geometry");
    std::string text;
    {
        std::ifstream in(file);
        if (in) {
            std::ostringstream s;
            s << in.rdbuf();
            text = s.str();
        }
    }
    std::istringstream lines(text);
    std::ostringstream out;
    bool replaced = false, inside = false;
    for (std::string line; std::getline(lines, line);) {
        if (inside && !line.empty() && line[0] != ' ') inside = false;
        if (!inside && line == "geometry:") {
            out << block;
            inside = replaced = true;
            continue;
        }
        if (!inside) out << line << "\n";
    }
    std::string result = out.str();
    if (!replaced) result += (result.empty() || result.back() == '\n' ? "" : "\n") + block;
    const service::ServiceConfig parsed = service::parse_config_yaml(result, file);
    service::validate(parsed);
    std::ofstream o(file, std::ios::trunc);
    o << result;
    if (!o) throw std::runtime_error("cannot write " + file);
}

int run_calibrate(const CalibrateArgs& a) {
    service::CalibrationOptions o;
    parse_board(a.board, o);
    if (!(a.square_mm > 0)) throw std::invalid_argument("--square-mm: the board's square size in mm, > 0");
    o.square_mm = a.square_mm;
    if (!a.print_board.empty()) {
        std::ofstream out(a.print_board, std::ios::trunc);
        out << service::checkerboard_svg(o.cols, o.rows, o.square_mm);
        if (!out) throw std::runtime_error("cannot write " + a.print_board);
        if (a.inputs.empty()) return 0;
    }
    const bool grabbing = a.grab >= 0;
    if (grabbing && !a.inputs.empty())
        throw std::invalid_argument(
            "give IMAGES or --grab N, not both (IMAGES: image files or folders; --grab N: N frames from the camera)");
    if (!grabbing)
        for (const CLI::Option* opt : a.grab_only)
            if (opt->count() > 0) throw std::invalid_argument(opt->get_name() + " goes with --grab N");
    if (!grabbing && a.inputs.empty())
        throw std::invalid_argument("no images given (IMAGES_DIR_OR_FILES..., or --grab N from the camera)");
    o.max_rms_px = a.max_rms;
    const bool show = !a.quiet && isatty(STDERR_FILENO) != 0;
    std::string grab_dir;
    std::size_t plate = 0;
    const std::vector<service::CalibrationView> views =
        grabbing ? grab_views(a, o, show, grab_dir, plate) : load_views(a.inputs);
    o.plate_view = grabbing ? plate : plate_view_index(view_names(views), a.plate_view, "images given");
    if (show)
        o.progress = [](std::size_t done, std::size_t total, const std::string& what) {
            std::cerr << "\r\033[K[" << done << "/" << total << "] " << what << std::flush;
        };
    service::CalibrationResult r;
    try {
        r = service::calibrate(views, o);
    } catch (...) {
        if (show) std::cerr << "\r\033[K" << std::flush;
        throw;
    }
    if (show) std::cerr << "\r\033[K" << std::flush;
    if (!a.report.empty()) service::write_calibration_report(r, views, a.report);
    if (!a.write.empty()) write_geometry(a.write, r.geometry());
    nlohmann::ordered_json line = nlohmann::ordered_json::parse(service::calibration_json(r));
    line["plate_view"] = r.views[r.plate_view].name;
    if (grabbing) line["grab_dir"] = grab_dir;
    std::cout << line.dump() << std::endl;
    return 0;
}

}  // namespace

Command add_calibrate_command(CLI::App& app) {
    auto a = std::make_shared<CalibrateArgs>();
    auto* c = app.add_subcommand(
        "calibrate",
        "Camera intrinsics, lens distortion and pose from checkerboard views: image files, or --grab N frames from "
        "the configured camera (docs/commissioning.md)");
    c->add_option("IMAGES", a->inputs,
                  "image files or folders of them (sorted by name); the board at several tilts (or --grab N)");
    c->add_option("--board", a->board, "inner corners COLSxROWS, e.g. 9x6")->required();
    c->add_option("--square-mm", a->square_mm, "square size in mm as printed")->required();
    c->add_option("--plate-view", a->plate_view,
                  "the image with the board lying flat on the plate: a file name or its number from 1 "
                  "(default: the first image, or the first grabbed frame)");
    c->add_option("--grab", a->grab,
                  "take N frames (>= 5, better 10-15) from the camera seamtrackd is configured with instead of "
                  "IMAGES: the first at once (the plate view), then one every --grab-interval-ms while you move "
                  "the board; saved as PNG in --grab-dir")
        ->check(CLI::Range(0, 500));
    a->grab_only.push_back(
        c->add_option("--config", a->config, "seamtrackd's YAML config: its camera (and geometry frame size)"));
    a->grab_only.push_back(c->add_option("--camera", a->camera,
                                         "camera source, overrides the config's camera.source as seamtrackd "
                                         "--camera does: sim | IPv4 | Aravis device id | file:PATH"));
    a->grab_only.push_back(c->add_option("--grab-interval-ms", a->grab_interval_ms,
                                         "the pause between grabbed frames, to move the board (default 2000)")
                               ->check(CLI::Range(0, 600000)));
    a->grab_only.push_back(c->add_option("--grab-timeout-ms", a->grab_timeout_ms,
                                         "refuse when the camera opens or sends no frame for this long (default 5000)")
                               ->check(CLI::Range(1, 600000)));
    a->grab_only.push_back(c->add_option("--grab-dir", a->grab_dir,
                                         "save the grabbed frames here as grab_01.png ... (a new or empty folder; "
                                         "default seamtrack-grab-YYYYMMDD-HHMMSS in the current folder)"));
    c->add_option("--write", a->write, "write the geometry block into this YAML config (replaced; the rest kept)");
    c->add_option("--report", a->report, "write report.json, report.txt and per-view PNGs with residuals here");
    c->add_option("--max-rms", a->max_rms, "refuse a reprojection RMS above this, px")->check(CLI::PositiveNumber);
    c->add_option("--print-board", a->print_board,
                  "write a printable board (SVG, true size) of --board and --square-mm");
    c->add_flag("--quiet", a->quiet, "no progress on the terminal");
    return {c, "seamtrack calibrate", [a] { return run_calibrate(*a); }};
}

}  // namespace seamtrack::tools
