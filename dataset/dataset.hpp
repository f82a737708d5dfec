// Reader/writer for the seam dataset format (tests/data/datasets/FORMAT.md):
// meta.json, truth.csv / prediction CSVs and the frames/NNNNNN.png files.
// Every input problem is reported as a DatasetError whose message is one line
// naming the offending file, so the CLI can print it and exit 2.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <nlohmann/json_fwd.hpp>
#include <opencv2/core/mat.hpp>

#include "vision/camera_geometry.hpp"

namespace seamtrack::eval {

// Bad input (missing/malformed/unreadable file). what() is one line naming the file.
class DatasetError : public std::runtime_error {
public:
    explicit DatasetError(const std::string& msg);
};

// Line names in file order; index = vision::LineId (0 calibration, 1 groove).
inline constexpr std::array<std::string_view, 2> kLineNames{"calibration", "groove"};
// Index of a line name, or -1.
int line_index(std::string_view name);

struct DatasetMeta {
    std::string name;          // "name" key, else the folder name
    int width = 0;
    int height = 0;
    double fps = 0;            // optional key; 0 when absent
    int frames = 0;
    std::vector<int> rows;     // truth/prediction rows, unique, within [0, height)
    vision::CameraGeometry camera;  // incl. width/height
    double travel_mm_per_frame = 0;  // optional key; 0 when absent
    double line_spacing_mm = 0;
    int ref_row = 0;
    double mm_per_px_at_ref = 0;
    // Optional key "plate_truth": file name (in the dataset folder) of the plate-frame
    // truth at ref_row (see PlateTruthTable). Empty when the key is absent.
    std::string plate_truth;
};

// Parses meta.json text; `file` names the source in error messages.
DatasetMeta parse_meta(const std::string& text, const std::string& file);
// Reads DIR/meta.json (DIR must exist).
DatasetMeta load_meta(const std::filesystem::path& dir);
// The meta.json object for `m`, what parse_meta reads back: format, name, size, frames,
// rows, lines, camera, travel, spacing, ref_row, mm_per_px_at_ref; fps only when > 0 and
// plate_truth only when set. The one writer of the format's keys: a writer adds its own
// keys to it (synth its "generator", a recording its "recording").
nlohmann::json meta_json(const DatasetMeta& m);

// One (frame, line) entry of a truth or prediction table.
struct SeamEntry {
    double confidence = 1.0;   // truth: 1; prediction: the cell (empty = 0)
    std::vector<double> x;     // per column of SeamTable::columns; NaN = no estimate
};

// A truth or prediction CSV. Keys are (frame, line index); a later duplicate
// row replaces an earlier one, as in score.py's dict.
struct SeamTable {
    std::vector<std::string> columns;  // y-column names in file order, e.g. "y0", "y4"
    bool has_confidence = false;
    std::map<std::pair<std::int64_t, int>, SeamEntry> entries;
};

// Column names "y<r>" for the given rows.
std::vector<std::string> row_columns(const std::vector<int>& rows);

// Parses CSV text. Header must contain "frame" and "line"; every column whose
// name starts with 'y' is a position column (score.py's rule); "confidence" is
// read when present; other columns are ignored. Cells: empty, "nan" = NaN.
// Stricter than score.py on purpose: a row with the wrong number of fields,
// an unknown line name, an unparsable number or a duplicate header is an error.
SeamTable parse_table(const std::string& text, const std::string& file);
SeamTable read_table(const std::filesystem::path& path);

// Writes frame,line,[confidence,]y... ordered by (frame, line). decimals < 0
// writes the shortest text that parses back to the same double, so a score
// computed in memory equals one computed from the file. NaN = empty cell.
// Throws std::runtime_error when the file cannot be written.
void write_table(const std::filesystem::path& path, const SeamTable& table, int decimals = -1);
std::string format_table(const SeamTable& table, int decimals = -1);

// DIR/truth.csv, checked against meta: columns == y<r> for meta.rows in order,
// frames within [0, meta.frames), both lines for every frame, at least one frame.
SeamTable load_truth(const std::filesystem::path& dir, const DatasetMeta& meta);

// Plate-frame truth at meta.ref_row, one row per frame (optional file, written by
// `seamtrack synth`; meta.json key "plate_truth" names it, default plate_truth.csv):
//   frame,calibration_mm,groove_mm,spacing_mm,heading_deg,curvature_per_m
// offsets = lateral plate X of each line at ref_row's plate Z (+ = right of cx), spacing
// groove - calibration, heading = atan(dX/dZ) of the groove there (+ = drifting right),
// curvature = X''/(1+X'^2)^1.5 in 1/m: the quantities of Measurement / registers 8-17.
inline constexpr const char* kPlateTruthFile = "plate_truth.csv";
inline constexpr std::array<std::string_view, 6> kPlateTruthColumns{
    "frame", "calibration_mm", "groove_mm", "spacing_mm", "heading_deg", "curvature_per_m"};

struct PlateTruthRow {
    std::array<double, 2> offset_mm{0, 0};  // index LineId
    double spacing_mm = 0;
    double heading_deg = 0;
    double curvature_per_m = 0;
};

struct PlateTruthTable {
    int row = 0;                                   // image row the values refer to (meta.ref_row)
    std::map<std::int64_t, PlateTruthRow> frames;  // by frame number
};

// Parses plate-truth CSV text: the header must hold the six columns above (any order,
// other columns ignored), every data row a frame in [0, frames) given once, and numbers
// in every cell (empty / "nan" = unknown, NaN). `file` names the source in errors.
PlateTruthTable parse_plate_truth(const std::string& text, const std::string& file, int frames);
// The dataset's plate truth: nullopt when meta has no "plate_truth" key and DIR holds no
// plate_truth.csv; DatasetError (naming the file) when the named file is missing or
// malformed, or does not give every frame of meta.frames.
std::optional<PlateTruthTable> load_plate_truth(const std::filesystem::path& dir, const DatasetMeta& meta);
// Writes the table in frame order, numbers as shortest round-trip text.
// Throws std::runtime_error when the file cannot be written.
void write_plate_truth(const std::filesystem::path& path, const PlateTruthTable& table);
std::string format_plate_truth(const PlateTruthTable& table);

// DIR/frames/NNNNNN.png (at least 6 digits, zero padded).
std::filesystem::path frame_path(const std::filesystem::path& dir, std::uint64_t n);
// Checks frames/ holds exactly meta.frames PNGs numbered 0..frames-1.
void check_frame_files(const std::filesystem::path& dir, const DatasetMeta& meta);
// Decodes frame n; must be 8-bit single-channel of meta's size. Colour or
// 16-bit PNGs are refused rather than converted: the format promises 8-bit
// grey, and silently converting would hide a wrong dataset.
cv::Mat load_frame(const std::filesystem::path& dir, const DatasetMeta& meta, std::uint64_t n);

// Whole file as a string; DatasetError naming the file when unreadable.
std::string read_text_file(const std::filesystem::path& path);
// `text` as the whole file (truncated first); std::runtime_error "<path>: cannot open for
// writing" or "<path>: write failed".
void write_text_file(const std::filesystem::path& path, std::string_view text);

// Number formatting shared with the writers: shortest round-trip (decimals < 0) or fixed.
std::string format_number(double v, int decimals = -1);

}  // namespace seamtrack::eval
