#include "service/eval/synth.hpp"

#include <cmath>
#include <fstream>
#include <limits>
#include <stdexcept>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "dataset/dataset.hpp"
#include "sim/plate_truth.hpp"

namespace seamtrack::eval {

namespace fs = std::filesystem;

namespace {

void check_options(const SynthOptions& opt) {
    const vision::SceneSpec& spec = opt.spec;
    const auto& cam = spec.camera;
    if (const char* why = cam.invalid_reason(); why && *why)
        throw std::invalid_argument(std::string("camera: ") + why);
    if (opt.frames < 1 || opt.frames > 1000000) throw std::invalid_argument("--frames must be 1..1000000");
    if (opt.row_step < 1) throw std::invalid_argument("row step must be >= 1");
    if (!(opt.fps > 0)) throw std::invalid_argument("--fps must be > 0");
    if (!(spec.line_spacing_mm > 0)) throw std::invalid_argument("--spacing must be > 0");
    if (!(opt.prior_spacing_mm >= 0)) throw std::invalid_argument("--prior-spacing must be > 0");
}

// Creates outdir/frames (outdir must be empty unless force) without stale frames.
void prepare_folder(const fs::path& outdir, bool force) {
    std::error_code ec;
    if (fs::exists(outdir, ec)) {
        if (!fs::is_directory(outdir, ec)) throw std::invalid_argument(outdir.string() + ": exists and is not a directory");
        if (!fs::is_empty(outdir, ec) && !force)
            throw std::invalid_argument(outdir.string() + ": not empty (use --force to overwrite)");
    }
    const fs::path fdir = outdir / "frames";
    fs::create_directories(fdir, ec);
    if (ec) throw std::runtime_error(fdir.string() + ": cannot create: " + ec.message());
    // Stale frames from an earlier, longer run would break the frame count check.
    for (fs::directory_iterator it(fdir, ec), end; !ec && it != end; it.increment(ec))
        if (it->path().extension() == ".png") fs::remove(it->path(), ec);
}

// Renders and writes each frame, with its truth at `rows` and its plate-frame truth at plate.row.
void write_frames(const fs::path& outdir, const SynthOptions& opt, const std::vector<int>& rows, SeamTable& truth,
                  PlateTruthTable& plate) {
    const vision::SceneSpec& spec = opt.spec;
    const auto& cam = spec.camera;
    const vision::SceneGenerator gen(spec, opt.seed);
    vision::SceneSpec blank_spec = spec;
    blank_spec.lines_visible = false;
    const vision::SceneGenerator blank(blank_spec, opt.seed);
    for (int n = 0; n < opt.frames; ++n) {
        const bool lines = opt.lines_end < 0 || n < opt.lines_end;
        const vision::SceneFrame f = (lines ? gen : blank).render(static_cast<std::uint64_t>(n));
        if (f.image.empty() || f.image.type() != CV_8UC1 || f.image.cols != cam.width || f.image.rows != cam.height)
            throw std::runtime_error("scene generator returned a frame of the wrong size/type");
        const fs::path p = frame_path(outdir, static_cast<std::uint64_t>(n));
        if (!cv::imwrite(p.string(), f.image)) throw std::runtime_error(p.string() + ": cannot write");
        for (int line = 0; line < 2; ++line) {
            const auto& tx = f.truth_x[static_cast<std::size_t>(line)];
            SeamEntry e;
            for (int y : rows) {
                const double v = static_cast<std::size_t>(y) < tx.size() ? tx[static_cast<std::size_t>(y)]
                                                                         : std::numeric_limits<double>::quiet_NaN();
                e.x.push_back(std::isfinite(v) ? v : std::numeric_limits<double>::quiet_NaN());
            }
            truth.entries[{n, line}] = std::move(e);
        }
        const vision::PlateTruth pt = vision::plate_truth_at_row(spec, f, plate.row);
        plate.frames[n] = PlateTruthRow{pt.offset_mm, pt.spacing_mm, pt.heading_deg, pt.curvature_per_m};
    }
}

// Extra keys (ignored by readers) that make the sequence reproducible.
nlohmann::json generator_json(const SynthOptions& opt) {
    const vision::SceneSpec& spec = opt.spec;
    return {
        {"seed", opt.seed},
        {"groove", spec.groove == vision::GrooveStyle::kBevel ? "bevel" : "engraved"},
        {"calibration_x_mm", spec.calibration_x_mm},
        {"heading_deg", spec.heading_deg},
        {"curvature_per_m", spec.curvature_per_m},
        {"drift_mm_per_frame", spec.drift_mm_per_frame},
        {"calibration_bright", spec.calibration_bright},
        {"calibration_wear", spec.calibration_wear},
        {"rust", spec.rust},
        {"scratches", spec.scratches},
        {"glare", spec.glare},
        {"flame", spec.flame},
        {"noise_sigma", spec.noise_sigma},
        {"texture", spec.texture},
        {"nicks", spec.nicks},
        {"blur_px", spec.blur_px},
        {"plate_level", spec.plate_level},
        {"lines_visible", spec.lines_visible},
        {"lines_end", opt.lines_end},               // from this frame on, no lines (-1: never)
        {"line_spacing_mm", spec.line_spacing_mm},  // rendered (meta's line_spacing_mm is the prior)
        {"calibration_width_mm", spec.calibration_width_mm},
        {"calibration_contrast", spec.calibration_contrast},
        {"groove_width_mm", spec.groove_width_mm},
        {"groove_contrast", spec.groove_contrast},
        {"bevel_width_mm", spec.bevel_width_mm},
        {"gap_width_mm", spec.gap_width_mm},
        {"bevel_contrast", spec.bevel_contrast},
        {"bevel_sign", spec.bevel_sign},
        {"exposure_gain", spec.exposure_gain},
        {"vignetting", spec.vignetting},
        {"grinding", spec.grinding},
        {"scratches_parallel", spec.scratches_parallel},
        {"motion_blur_px", spec.motion_blur_px},
        {"lateral_osc_mm", spec.lateral_osc_mm},
        {"lateral_osc_period_frames", spec.lateral_osc_period_frames},
        {"lateral_osc_phase_deg", spec.lateral_osc_phase_deg},
    };
}

nlohmann::json synth_meta(const fs::path& outdir, const SynthOptions& opt, const std::vector<int>& rows, int ref_row) {
    const vision::SceneSpec& spec = opt.spec;
    const auto& cam = spec.camera;
    fs::path norm = outdir.lexically_normal();
    if (norm.filename().empty()) norm = norm.parent_path();
    DatasetMeta m;
    m.name = opt.name.empty() ? norm.filename().string() : opt.name;
    m.width = cam.width;
    m.height = cam.height;
    m.fps = opt.fps;
    m.frames = opt.frames;
    m.rows = rows;
    m.camera = cam;
    m.travel_mm_per_frame = spec.travel_mm_per_frame;
    m.line_spacing_mm = opt.prior_spacing_mm > 0 ? opt.prior_spacing_mm : spec.line_spacing_mm;
    m.ref_row = ref_row;
    m.mm_per_px_at_ref = cam.mm_per_px(ref_row);
    m.plate_truth = kPlateTruthFile;  // plate-frame truth at ref_row (dataset.hpp, PlateTruthTable)
    nlohmann::json meta = meta_json(m);
    if (!opt.description.empty()) meta["description"] = opt.description;
    meta["generator"] = generator_json(opt);
    return meta;
}

}  // namespace

void write_synth_dataset(const fs::path& outdir, const SynthOptions& opt) {
    check_options(opt);
    prepare_folder(outdir, opt.force);
    const auto& cam = opt.spec.camera;
    std::vector<int> rows;
    for (int y = 0; y < cam.height; y += opt.row_step) rows.push_back(y);
    const int ref_row = cam.height - 1;

    SeamTable truth;
    truth.columns = row_columns(rows);
    // What the engine reports at the torch row (ref_row), from the generator's exact path.
    PlateTruthTable plate;
    plate.row = ref_row;
    write_frames(outdir, opt, rows, truth, plate);
    write_table(outdir / "truth.csv", truth, 3);
    write_plate_truth(outdir / kPlateTruthFile, plate);
    write_text_file(outdir / "meta.json", synth_meta(outdir, opt, rows, ref_row).dump(1) + "\n");
}

}  // namespace seamtrack::eval
