// Runs the engine over a dataset's frames in order, times only the engine
// call, turns each Measurement into prediction rows and scores them.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "dataset/dataset.hpp"
#include "service/eval/plate_score.hpp"
#include "service/eval/scorer.hpp"

namespace seamtrack::eval {

struct EvalOptions {
    std::string mode = "detect";    // "detect" (detection alone) | "track" (particle-filter engine)
    int threads = 0;                // 0 = all cores; sets cv::setNumThreads
    std::uint64_t seed = 1;
    std::optional<int> max_frames;  // evaluate only frames [0, max_frames)
    bool progress = false;          // "\r" counter on stderr
};

struct EvalResult {
    DatasetMeta meta;
    std::optional<PlateScore> plate;  // when the dataset has plate_truth.csv: asserted frames only
    SeamTable predictions;          // exactly what is (or would be) written
    Score score;
    std::vector<double> engine_ms;  // per frame
    std::string mode_run;           // mode actually run
    std::string mode_note;          // non-empty when the requested mode was replaced
    int threads = 0;                // cv::getNumThreads() during the run
    std::uint64_t seed = 1;
    int frames_evaluated = 0;
    bool frames_limited = false;    // scoring restricted to the evaluated frames
    std::array<double, 3> mode_share{0, 0, 0};  // track mode: share of frames detecting, tracking, lost
    int redetections = 0, relocks = 0;          // track mode
};

// Throws DatasetError on bad input, std::runtime_error on other failures.
EvalResult run_eval(const std::filesystem::path& dataset, const EvalOptions& opt);

// The one-line summary: score.py's keys plus engine timing and run info.
nlohmann::json summary_json(const EvalResult& r);

}  // namespace seamtrack::eval
