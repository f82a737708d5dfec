// The acceptance figures on the five sample datasets (tests/data/datasets, copies
// of the shared samples), through the real tool, `seamtrack eval DATASET
// --mode detect|track --threads 1`:
//   detection alone: acc_both >= 0.95, confident_wrong <= 0.005,
//                    groove_err_px_p95 <= 1 px, asserted >= 0.90;
//   tracking:        acc_both >= 0.99, confident_wrong <= 0.005,
//                    asserted >= 0.95, acc_groove >= 0.99;
//   and tracking is no worse than detection alone (acc_both within 0.01).
// A missing dataset fails the test, naming the path: the data is part of the
// repository.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <string>
#include <utility>

#include <nlohmann/json.hpp>

namespace fs = std::filesystem;

namespace {

const fs::path kDatasets = fs::path(SEAMTRACK_SOURCE_DIR) / "tests" / "data" / "datasets";

struct EvalRun {
    std::string cmd, output;  // output: stdout and stderr of the tool
    int status = -1;
    nlohmann::json summary;   // its last line, parsed (discarded when not JSON)
};

EvalRun run_eval(const std::string& name, const std::string& mode) {
    EvalRun r;
    r.cmd = std::string(SEAMTRACK_BIN_DIR) + "/seamtrack eval '" + (kDatasets / name).string() + "' --mode " + mode +
            " --threads 1 --no-predictions --quiet 2>&1";
    FILE* p = ::popen(r.cmd.c_str(), "r");
    if (!p) return r;
    char buf[4096];
    while (std::fgets(buf, sizeof buf, p)) r.output += buf;
    r.status = ::pclose(p);
    // The summary is the last line.
    const auto end = r.output.find_last_not_of('\n');
    if (end == std::string::npos) return r;
    const auto nl = r.output.rfind('\n', end);
    const auto start = nl == std::string::npos ? 0 : nl + 1;
    r.summary = nlohmann::json::parse(r.output.substr(start, end - start + 1), nullptr, false);
    return r;
}

// One run per (dataset, mode) per process: the comparison test reuses the
// results of the acceptance tests when they ran in the same binary.
const EvalRun& eval(const std::string& name, const std::string& mode) {
    static std::map<std::pair<std::string, std::string>, EvalRun> cache;
    const auto key = std::make_pair(name, mode);
    auto it = cache.find(key);
    if (it == cache.end()) it = cache.emplace(key, run_eval(name, mode)).first;
    return it->second;
}

// A figure of the summary; NaN when absent or null (score.py's Infinity / NaN),
// so that every bound on it fails.
double figure(const nlohmann::json& j, const char* key) {
    const auto it = j.find(key);
    return it != j.end() && it->is_number() ? it->get<double>() : std::numeric_limits<double>::quiet_NaN();
}

int frames_in_meta(const fs::path& dataset) {
    std::ifstream in(dataset / "meta.json");
    const nlohmann::json m = nlohmann::json::parse(in, nullptr, false);
    return m.is_object() ? m.value("frames", -1) : -1;
}

class SampleDataset : public ::testing::TestWithParam<const char*> {
protected:
    fs::path dir() const { return kDatasets / GetParam(); }
    // Checks that the dataset is there and that the tool ran over all of it.
    void expect_complete_run(const EvalRun& r, const std::string& mode) const {
        EXPECT_EQ(r.status, 0) << r.cmd << "\n" << r.output;
        ASSERT_TRUE(r.summary.is_object()) << "no JSON summary from: " << r.cmd << "\n" << r.output;
        EXPECT_EQ(r.summary.value("mode", ""), mode);
        EXPECT_EQ(r.summary.value("frames", 0), frames_in_meta(dir())) << "not every frame was evaluated";
        EXPECT_GT(r.summary.value("frames", 0), 0);
    }
    void SetUp() override {
        ASSERT_TRUE(fs::exists(dir() / "meta.json"))
            << "sample dataset missing: " << dir() << " (tests/data/datasets is part of the repository)";
    }
};

TEST_P(SampleDataset, DetectionAloneMeetsTheAcceptanceFigures) {
    const EvalRun& r = eval(GetParam(), "detect");
    ASSERT_NO_FATAL_FAILURE(expect_complete_run(r, "detect"));
    const nlohmann::json& j = r.summary;
    std::printf("%s detect: acc_both %.4f confident_wrong %.4f asserted %.4f groove_err_px_p95 %.3f engine_ms_p50 %.3f\n",
                GetParam(), figure(j, "acc_both"), figure(j, "confident_wrong"), figure(j, "asserted"),
                figure(j, "groove_err_px_p95"), figure(j, "engine_ms_p50"));
    EXPECT_GE(figure(j, "acc_both"), 0.95);
    EXPECT_LE(figure(j, "confident_wrong"), 0.005);
    EXPECT_GE(figure(j, "asserted"), 0.90);
    EXPECT_LE(figure(j, "groove_err_px_p95"), 1.0) << "(nan: null in the summary, some groove missed)";
}

TEST_P(SampleDataset, TrackingMeetsTheAcceptanceFigures) {
    const EvalRun& r = eval(GetParam(), "track");
    ASSERT_NO_FATAL_FAILURE(expect_complete_run(r, "track"));
    const nlohmann::json& j = r.summary;
    std::printf("%s track: acc_both %.4f acc_groove %.4f confident_wrong %.4f asserted %.4f share_tracking %.3f "
                "redetections %d\n",
                GetParam(), figure(j, "acc_both"), figure(j, "acc_groove"), figure(j, "confident_wrong"),
                figure(j, "asserted"), figure(j, "share_tracking"), j.value("redetections", -1));
    EXPECT_FALSE(j.contains("mode_note")) << j.value("mode_note", "");
    EXPECT_GE(figure(j, "acc_both"), 0.99);
    EXPECT_LE(figure(j, "confident_wrong"), 0.005);
    EXPECT_GE(figure(j, "asserted"), 0.95);
    EXPECT_GE(figure(j, "acc_groove"), 0.99);  // d3: the groove is held through the flame
}

TEST_P(SampleDataset, TrackingIsNoWorseThanDetectionAlone) {
    const EvalRun& d = eval(GetParam(), "detect");
    ASSERT_NO_FATAL_FAILURE(expect_complete_run(d, "detect"));
    const EvalRun& t = eval(GetParam(), "track");
    ASSERT_NO_FATAL_FAILURE(expect_complete_run(t, "track"));
    const double detect = figure(d.summary, "acc_both"), track = figure(t.summary, "acc_both");
    std::printf("%s: acc_both detect %.4f track %.4f\n", GetParam(), detect, track);
    EXPECT_GE(track, detect - 0.01) << "tracking loses frames detection alone gets right";
}

INSTANTIATE_TEST_SUITE_P(Samples, SampleDataset,
                         ::testing::Values("d1_straight_rust", "d2_curve_glare", "d3_flame", "d4_lowlight_blur",
                                           "d5_fast_curve"),
                         [](const ::testing::TestParamInfo<const char*>& info) { return std::string(info.param); });

}  // namespace
