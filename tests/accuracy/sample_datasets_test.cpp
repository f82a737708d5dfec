// The acceptance figures of detection alone on the sample datasets, through the
// real tool: `seamtrack eval DATASET --mode detect` must reach acc_both >= 0.97,
// confident_wrong <= 0.01 and a groove p95 error <= 1 px on each.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

namespace fs = std::filesystem;

namespace {

const fs::path kDatasets = fs::path(SEAMTRACK_SOURCE_DIR) / ".." / "shared" / "datasets";

nlohmann::json run_eval(const std::string& name, const std::string& mode = "detect") {
    const std::string cmd = std::string(SEAMTRACK_BIN_DIR) + "/seamtrack eval '" + (kDatasets / name).string() +
                            "' --mode " + mode + " --no-predictions --quiet 2>/dev/null";
    FILE* p = ::popen(cmd.c_str(), "r");
    if (!p) return {};
    std::string out, last;
    char buf[4096];
    while (std::fgets(buf, sizeof buf, p)) out += buf;
    const int rc = ::pclose(p);
    EXPECT_EQ(rc, 0) << cmd;
    // The summary is the last line.
    const auto end = out.find_last_not_of('\n');
    if (end == std::string::npos) return {};
    const auto start = out.rfind('\n', end);
    last = out.substr(start == std::string::npos ? 0 : start + 1, end - (start == std::string::npos ? 0 : start + 1) + 1);
    return nlohmann::json::parse(last, nullptr, false);
}

class SampleDataset : public ::testing::TestWithParam<const char*> {};

TEST_P(SampleDataset, DetectionAloneMeetsTheAcceptanceFigures) {
    if (!fs::exists(kDatasets / GetParam() / "meta.json")) GTEST_SKIP() << "sample dataset not found at " << kDatasets;
    const nlohmann::json j = run_eval(GetParam());
    ASSERT_TRUE(j.is_object()) << "no JSON summary from seamtrack eval";
    std::printf("%s: acc_both %.4f confident_wrong %.4f groove_err_px_p95 %.3f engine_ms_p50 %.3f\n", GetParam(),
                j.value("acc_both", -1.0), j.value("confident_wrong", -1.0), j.value("groove_err_px_p95", -1.0),
                j.value("engine_ms_p50", -1.0));
    EXPECT_GE(j.at("acc_both").get<double>(), 0.97);
    EXPECT_LE(j.at("confident_wrong").get<double>(), 0.01);
    ASSERT_TRUE(j.at("groove_err_px_p95").is_number());
    EXPECT_LE(j.at("groove_err_px_p95").get<double>(), 1.0);
}

// Tracking (issue 4): acc_both >= 0.99 and confident_wrong <= 0.005 on each sample.
TEST_P(SampleDataset, TrackingMeetsTheAcceptanceFigures) {
    if (!fs::exists(kDatasets / GetParam() / "meta.json")) GTEST_SKIP() << "sample dataset not found at " << kDatasets;
    const nlohmann::json j = run_eval(GetParam(), "track");
    ASSERT_TRUE(j.is_object()) << "no JSON summary from seamtrack eval";
    std::printf("%s track: acc_both %.4f confident_wrong %.4f asserted %.4f share_tracking %.3f redetections %d\n",
                GetParam(), j.value("acc_both", -1.0), j.value("confident_wrong", -1.0), j.value("asserted", -1.0),
                j.value("share_tracking", -1.0), j.value("redetections", -1));
    EXPECT_EQ(j.value("mode", ""), "track");
    EXPECT_GE(j.at("acc_both").get<double>(), 0.99);
    EXPECT_LE(j.at("confident_wrong").get<double>(), 0.005);
    EXPECT_GE(j.at("acc_groove").get<double>(), 0.99);  // d3: the groove is held through the flame
}

INSTANTIATE_TEST_SUITE_P(Samples, SampleDataset,
                         ::testing::Values("d1_straight_rust", "d2_curve_glare", "d3_flame"));

}  // namespace
