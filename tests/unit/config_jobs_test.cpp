// The `jobs:` list of records (service/config/config_keys.cpp, kJobKeys): read,
// checked and written like the keys, job 0 the top-level settings, and handed to
// the pipeline and the Modbus server.
#include <gtest/gtest.h>

#include <string>

#include "service/config/config_keys.hpp"
#include "service/config/service_config.hpp"
#include "service/daemon/daemon.hpp"

namespace svc = seamtrack::service;

namespace {

svc::ServiceConfig parse(const std::string& yaml) {
    svc::ServiceConfig c = svc::parse_config_yaml(yaml, "t.yaml");
    svc::validate(c);
    return c;
}

std::string error_of(const std::string& yaml) {
    try {
        parse(yaml);
    } catch (const svc::ConfigError& e) {
        return e.what();
    }
    return "";
}

const char* const kTwoJobs = R"(engine:
  expected_spacing_mm: 30
  torch_row: 400
jobs:
  - {name: "bevel 40", expected_spacing_mm: 40, groove: bevel}
  - name: mirrored
    line_order: left
    torch_row: 500
    min_confidence: 0.7
    spacing_sigma_rel: 0.2
)";

}  // namespace

TEST(ConfigJobs, WithoutAListThereIsOnlyJobZeroFromTheTopLevelSettings) {
    const svc::ServiceConfig c = parse("engine: {expected_spacing_mm: 41, torch_row: 300, min_confidence: 0.6}\n");
    EXPECT_TRUE(c.jobs.empty());
    EXPECT_EQ(svc::job_count(c), 1u);
    const svc::JobConfig j0 = svc::job_at(c, 0);
    EXPECT_EQ(j0.name, "default");
    EXPECT_EQ(j0.expected_spacing_mm, 41);
    EXPECT_EQ(j0.torch_row, 300);
    EXPECT_EQ(j0.min_confidence, 0.6);
    EXPECT_EQ(j0.line_order, svc::LineOrder::kGrooveRight);
    EXPECT_EQ(svc::make_modbus_server_config(c).command_limits.job_count, 1);
}

TEST(ConfigJobs, AJobLeavesOutWhatJobZeroSets) {
    const svc::ServiceConfig c = parse(kTwoJobs);
    ASSERT_EQ(c.jobs.size(), 2u);
    EXPECT_EQ(c.jobs[0].name, "bevel 40");
    EXPECT_EQ(c.jobs[0].expected_spacing_mm, 40);
    EXPECT_EQ(c.jobs[0].groove, svc::JobGroove::kBevel);
    EXPECT_EQ(c.jobs[0].torch_row, 400);           // job 0's
    EXPECT_EQ(c.jobs[1].expected_spacing_mm, 30);  // job 0's
    EXPECT_EQ(c.jobs[1].line_order, svc::LineOrder::kGrooveLeft);
    EXPECT_EQ(c.jobs[1].torch_row, 500);
    EXPECT_EQ(c.jobs[1].min_confidence, 0.7);
    EXPECT_EQ(c.jobs[1].spacing_sigma_rel, 0.2);
    EXPECT_EQ(svc::job_count(c), 3u);
    EXPECT_EQ(svc::job_at(c, 2).name, "mirrored");
    EXPECT_THROW(svc::job_at(c, 3), std::out_of_range);
}

TEST(ConfigJobs, JobsReachThePipelineAndTheModbusServer) {
    const svc::ServiceConfig c = parse(kTwoJobs);
    const svc::PipelineConfig p = svc::make_pipeline_config(c);
    ASSERT_EQ(p.jobs.size(), 3u);
    EXPECT_EQ(p.jobs[0].name, "default");
    EXPECT_EQ(p.jobs[0].expected_spacing_mm, 30);
    EXPECT_FALSE(p.jobs[0].mirrored);
    EXPECT_EQ(p.jobs[1].expected_spacing_mm, 40);
    EXPECT_FALSE(p.jobs[1].engraved_only);
    EXPECT_TRUE(p.jobs[2].mirrored);
    EXPECT_EQ(p.jobs[2].torch_row, 500);
    EXPECT_EQ(p.jobs[2].min_confidence, 0.7);
    EXPECT_EQ(svc::make_modbus_server_config(c).command_limits.job_count, 3);
}

TEST(ConfigJobs, ToYamlWritesTheListAndReadsItBack) {
    const svc::ServiceConfig c = parse(kTwoJobs);
    const std::string yaml = svc::to_yaml(c);
    EXPECT_NE(yaml.find("jobs: [{name: \"bevel 40\", expected_spacing_mm: 40"), std::string::npos) << yaml;
    svc::ServiceConfig back = svc::parse_config_yaml(yaml, "");
    back.config_file = c.config_file;
    EXPECT_EQ(back.jobs, c.jobs);
    EXPECT_TRUE(back == c);
    static const svc::ServiceConfig defaults;  // (a temporary draws a false -Wmaybe-uninitialized from GCC 12)
    EXPECT_NE(svc::to_yaml(defaults).find("jobs: []"), std::string::npos);
}

TEST(ConfigJobs, BadJobsAreRefusedNamingTheJobAndKey) {
    EXPECT_NE(error_of("jobs: {name: x}\n").find("jobs: expected a list of jobs"), std::string::npos);
    EXPECT_NE(error_of("jobs: [3]\n").find("jobs[0]: expected a map of job keys"), std::string::npos);
    EXPECT_NE(error_of("jobs: [{name: a, spacing: 3}]\n").find("jobs[0]: unknown key \"spacing\""), std::string::npos);
    EXPECT_NE(error_of("jobs: [{expected_spacing_mm: 30}]\n").find("jobs[0].name: must be a non-empty name"),
              std::string::npos);
    EXPECT_NE(error_of("jobs: [{name: a}, {name: a}]\n").find("jobs[1].name: names a job listed before"),
              std::string::npos);
    EXPECT_NE(error_of("jobs: [{name: default}]\n").find("jobs[0].name: is job 0's name"), std::string::npos);
    EXPECT_NE(error_of("jobs: [{name: a, expected_spacing_mm: -1}]\n").find("jobs[0].expected_spacing_mm: must be > 0"),
              std::string::npos);
    EXPECT_NE(error_of("jobs: [{name: a, min_confidence: 2}]\n").find("jobs[0].min_confidence: must be in [0, 1]"),
              std::string::npos);
    EXPECT_NE(error_of("jobs: [{name: a, line_order: up}]\n").find("jobs[0].line_order: expected right or left"),
              std::string::npos);
    EXPECT_NE(error_of("jobs: [{name: a, groove: v}]\n").find("jobs[0].groove: expected auto, engraved or bevel"),
              std::string::npos);
    EXPECT_NE(error_of("jobs: [{name: a, torch_row: 576}]\n").find("jobs[0].torch_row: must be negative"),
              std::string::npos);
}

TEST(ConfigJobs, TheReloadDiffSeesTheListAsOneSetting) {
    const auto values = svc::config_values(parse(kTwoJobs));
    ASSERT_FALSE(values.empty());
    EXPECT_EQ(values.back().first, "jobs");
    EXPECT_NE(values.back().second.find("mirrored"), std::string::npos);
}
