// A recording (seamtrackd's POST /record, docs/operations.md "Recording and
// replaying"): a dataset folder (meta.json, frames/NNNNNN.png; no truth) plus
//   results.csv        one row per frame: what the service published for it
//   predictions.csv    the same lines in the prediction format (seamtrack eval --predictions)
//   engine_state.json  the engine's exact state before frame 0 (vision::EngineState)
// meta.json adds the key "recording" (trigger, engine settings, the whole
// configuration). Read and written here so the service, the file source and
// `seamtrack eval` agree on it.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "dataset/dataset.hpp"
#include "vision/tracking_engine.hpp"

namespace seamtrack::eval {

inline constexpr const char* kResultsFile = "results.csv";
inline constexpr const char* kRecordedPredictionsFile = "predictions.csv";
inline constexpr const char* kEngineStateFile = "engine_state.json";

// One frame's published result.
struct RecordedResult {
    std::int64_t frame = 0;              // dataset frame number, 0..
    std::uint64_t sequence = 0;          // the service's published sequence number
    std::uint64_t camera_frame_id = 0;   // the camera's frame id
    std::uint64_t engine_frame_id = 0;   // the id the engine was given (its randomness depends on it)
    double capture_time_s = 0;           // steady clock, seconds
    double travel_mm = -1;               // the travel the engine was given (<0: its configured default)
    bool engine_reset = false;           // the engine was reset (PLC re-detect) just before this frame
    std::string mode;                    // detecting | tracking | lost
    std::array<double, 2> offset_mm{0, 0};   // calibration, groove (the engine's, also when not valid)
    double spacing_mm = 0, heading_deg = 0, curvature_per_m = 0;
    std::array<double, 2> confidence{0, 0};  // calibration, groove
    bool found = false;                  // the engine placed a pair
    bool valid = false;                  // the Modbus valid bit as published
    std::array<std::vector<double>, 2> x;    // per line, x at meta.rows (NaN: none)
};

// results.csv's mode column for an engine mode: "detecting", "tracking" or "lost" (what the
// service writes and a replay compares).
const char* mode_name(vision::EngineMode m);

// Header of results.csv for these rows.
std::string results_header(const std::vector<int>& rows);
// One line of results.csv (no newline); numbers as shortest round-trip text.
std::string format_result_row(const RecordedResult& r);
// Parses results.csv; DatasetError naming `file` on a malformed row.
std::vector<RecordedResult> parse_results(const std::string& text, const std::string& file, std::size_t rows);
std::vector<RecordedResult> load_results(const std::filesystem::path& dir, const DatasetMeta& meta);

// engine_state.json text (every double as its 16 hex-digit bit pattern, so it is exact).
std::string format_engine_state(const vision::EngineState& s);
vision::EngineState parse_engine_state(const std::string& text, const std::string& file);

// The engine settings a recording carries (meta.json recording.engine), so a replay builds
// the engine the service ran.
struct RecordedEngine {
    vision::DetectorConfig detector;
    vision::TrackingConfig tracking;
    double min_confidence = 0.5;
};
// Fills detector.camera, line_spacing_mm, torch_row from meta and the rest from
// meta.json's recording.engine; nullopt-like false when meta.json has no "recording".
bool load_recorded_engine(const std::filesystem::path& dir, const DatasetMeta& meta, RecordedEngine& out);
// The "engine" object of recording (what load_recorded_engine reads back).
std::string recorded_engine_json(const vision::DetectorConfig& det, const vision::TrackingConfig& trk,
                                 double min_confidence);
// A folder is a recording when it holds results.csv beside meta.json.
bool is_recording(const std::filesystem::path& dir);

}  // namespace seamtrack::eval
