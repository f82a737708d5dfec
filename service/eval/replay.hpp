// `seamtrack eval REC` on a recording (dataset/recording.hpp): the engine the
// service ran (meta.json recording.engine), started from the live engine's
// saved state (engine_state.json) and given each frame's recorded id, travel
// and resets, over the recorded frames; compared with results.csv frame by
// frame. No truth is needed: the recording's own results are the reference.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "dataset/dataset.hpp"

namespace seamtrack::eval {

struct ReplayOptions {
    int threads = 1;             // OpenCV threads (the service's default is 1)
    bool progress = false;
};

struct ReplayResult {
    DatasetMeta meta;
    bool start_state = false;       // engine_state.json was there and restored
    int frames = 0;
    int mode_matches = 0;           // same engine mode as recorded
    int found_matches = 0;          // same "pair placed"
    int valid_consistent = 0;       // recorded valid implies asserted (both confidences >= min) in the replay
    double max_offset_diff_mm = 0;  // over both lines and every frame where both found a pair
    double max_confidence_diff = 0;
    double max_x_diff_px = 0;       // the line positions at meta.rows
    int first_mismatch = -1;        // first frame whose mode or offsets differ (-1: none)
    SeamTable predictions;          // the replay's, in the prediction format
    std::vector<double> engine_ms;
    bool reproduced() const;        // every mode equal and every offset within 1 µm
};

// Throws DatasetError on a malformed recording.
ReplayResult run_replay(const std::filesystem::path& dir, const ReplayOptions& opt);
nlohmann::json replay_json(const ReplayResult& r);

}  // namespace seamtrack::eval
