// seamtrack calibrate IMAGES_DIR_OR_FILES... --board COLSxROWS --square-mm S
//   [--plate-view IMAGE] [--write FILE] [--report DIR] [--max-rms PX] [--quiet]
// seamtrack calibrate --print-board FILE.svg --board COLSxROWS --square-mm S
// The camera's intrinsics, lens distortion and pose above the plate from
// checkerboard views (service/calibration/camera_calibration.hpp); prints one
// JSON line; refusals exit 2 with one line (docs/commissioning.md).
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "service/calibration/camera_calibration.hpp"
#include "service/config/service_config.hpp"
#include "tools/command.hpp"

namespace seamtrack::tools {

namespace {

namespace fs = std::filesystem;

struct CalibrateArgs {
    std::vector<std::string> inputs;
    std::string board = "9x6";
    double square_mm = 0;
    std::string plate_view;  // "" = the first image
    std::string write;
    std::string report;
    std::string print_board;
    double max_rms = 1.0;
    bool quiet = false;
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

std::size_t plate_view_index(const std::vector<service::CalibrationView>& views, const std::string& wanted) {
    if (wanted.empty()) return 0;
    for (std::size_t i = 0; i < views.size(); ++i)
        if (views[i].name == wanted || fs::path(views[i].name).filename() == fs::path(wanted).filename()) return i;
    throw std::invalid_argument("--plate-view " + wanted + " is not one of the images given");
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
    if (a.inputs.empty()) throw std::invalid_argument("no images given (IMAGES_DIR_OR_FILES...)");
    const std::vector<service::CalibrationView> views = load_views(a.inputs);
    o.plate_view = plate_view_index(views, a.plate_view);
    o.max_rms_px = a.max_rms;
    const bool show = !a.quiet && isatty(STDERR_FILENO) != 0;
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
    std::cout << service::calibration_json(r) << std::endl;
    return 0;
}

}  // namespace

Command add_calibrate_command(CLI::App& app) {
    auto a = std::make_shared<CalibrateArgs>();
    auto* c = app.add_subcommand(
        "calibrate", "Camera intrinsics, lens distortion and pose from checkerboard views (docs/commissioning.md)");
    c->add_option("IMAGES", a->inputs, "image files or folders of them (sorted by name); the board at several tilts");
    c->add_option("--board", a->board, "inner corners COLSxROWS, e.g. 9x6")->required();
    c->add_option("--square-mm", a->square_mm, "square size in mm as printed")->required();
    c->add_option("--plate-view", a->plate_view,
                  "the image with the board lying flat on the plate (default: the first)");
    c->add_option("--write", a->write, "write the geometry block into this YAML config (replaced; the rest kept)");
    c->add_option("--report", a->report, "write report.json, report.txt and per-view PNGs with residuals here");
    c->add_option("--max-rms", a->max_rms, "refuse a reprojection RMS above this, px")->check(CLI::PositiveNumber);
    c->add_option("--print-board", a->print_board,
                  "write a printable board (SVG, true size) of --board and --square-mm");
    c->add_flag("--quiet", a->quiet, "no progress on the terminal");
    return {c, "seamtrack calibrate", [a] { return run_calibrate(*a); }};
}

}  // namespace seamtrack::tools
