// The key table (service/config/config_keys.cpp) is the one list of keys: the
// documented example deploy/seamtrack.yaml lists exactly its keys, in its order,
// with its defaults; to_yaml(), the reader and the command line agree with it.
#include <gtest/gtest.h>

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <set>
#include <string>
#include <vector>

#include "service/config/config_keys.hpp"
#include "service/config/service_config.hpp"
#include "service/daemon/daemon.hpp"
#include "service/daemon/frame_undistorter.hpp"

namespace {

namespace svc = seamtrack::service;

// Named, not ServiceConfig{} temporaries (GCC 12 warns falsely about those).
const svc::ServiceConfig& defaults() {
    static const svc::ServiceConfig cfg;
    return cfg;
}

const std::string kDeployYaml = std::string(SEAMTRACK_SOURCE_DIR) + "/deploy/seamtrack.yaml";

// The leaf key paths of a YAML map, in document order ("camera.roi.x").
void leaf_paths(const YAML::Node& map, const std::string& prefix, std::vector<std::string>& out) {
    for (const auto& entry : map) {
        const std::string path = prefix.empty() ? entry.first.Scalar() : prefix + "." + entry.first.Scalar();
        if (entry.second.IsMap()) {
            leaf_paths(entry.second, path, out);
        } else {
            out.push_back(path);
        }
    }
}

std::vector<std::string> table_paths() {
    std::vector<std::string> out;
    for (const auto& k : svc::config_keys()) out.emplace_back(k.path);
    out.emplace_back("jobs");  // the list of records (job_keys()), written last
    return out;
}

TEST(ConfigKeys, DeployExampleListsExactlyTheTableKeysInOrder) {
    const YAML::Node root = YAML::LoadFile(kDeployYaml);
    ASSERT_TRUE(root.IsMap());
    std::vector<std::string> documented;
    leaf_paths(root, "", documented);
    EXPECT_EQ(documented, table_paths()) << "deploy/seamtrack.yaml and the key table (config_keys.cpp) differ";
}

TEST(ConfigKeys, DeployExampleHasTheTableDefaults) {
    const svc::ServiceConfig file = svc::load_config_file(kDeployYaml);
    for (const auto& k : svc::config_keys()) {
        EXPECT_EQ(svc::value_text(k, file), svc::default_text(k)) << "deploy/seamtrack.yaml: " << k.path;
    }
}

TEST(ConfigKeys, PathsAreUniqueAndFound) {
    std::set<std::string> seen;
    for (const auto& k : svc::config_keys()) {
        EXPECT_TRUE(seen.insert(std::string(k.path)).second) << "twice: " << k.path;
        EXPECT_EQ(svc::find_config_key(k.path), &k);
        EXPECT_FALSE(k.comment.empty()) << k.path;
    }
    EXPECT_EQ(svc::find_config_key("camera.nope"), nullptr);
}

TEST(ConfigKeys, ToYamlWritesEveryTableKeyOnce) {
    const YAML::Node root = YAML::Load(svc::to_yaml(defaults()));
    std::vector<std::string> written;
    leaf_paths(root, "", written);
    EXPECT_EQ(written, table_paths());
}

// The defaults pass validation; a value just outside a key's range is refused
// naming that key, one inside is accepted.
TEST(ConfigKeys, RangesAreWhatValidateChecks) {
    EXPECT_NO_THROW(svc::validate(defaults()));
    int checked = 0;
    for (const auto& k : svc::config_keys()) {
        if (!k.range.checked) continue;
        for (const bool low : {true, false}) {
            const double edge = low ? k.range.lo : k.range.hi;
            if (std::isinf(edge)) continue;
            const bool open = low ? k.range.lo_open : k.range.hi_open;
            svc::ServiceConfig cfg;
            const svc::ValueRef ref = svc::value_ref(k, cfg);
            // Just outside: the edge itself when open, one step beyond when closed.
            const double outside = open ? edge : (low ? edge - 1 : edge + 1);
            if (k.range.also && outside == *k.range.also) continue;
            if (auto* d = std::get_if<double*>(&ref)) {
                **d = outside;
            } else if (auto* i = std::get_if<int*>(&ref)) {
                **i = static_cast<int>(outside);
            } else if (auto* ms = std::get_if<std::chrono::milliseconds*>(&ref)) {
                **ms = std::chrono::milliseconds(static_cast<long long>(outside));
            } else if (auto* n = std::get_if<svc::CountRef>(&ref)) {
                if (outside < 0) continue;
                *n->value = static_cast<std::size_t>(outside);
            } else {
                ADD_FAILURE() << k.path << ": a range on a key that is not a number";
                continue;
            }
            try {
                svc::validate(cfg);
                ADD_FAILURE() << k.path << " = " << outside << " accepted";
            } catch (const svc::ConfigError& e) {
                EXPECT_EQ(std::string(e.what()).rfind(std::string(k.path) + ": must be ", 0), 0u)
                    << k.path << " = " << outside << ": " << e.what();
            }
            ++checked;
        }
    }
    EXPECT_GT(checked, 40);
}

TEST(ConfigKeys, EveryFlagIsInTheHelpWithItsKey) {
    std::vector<std::string> args{"seamtrackd", "--help"};
    std::vector<const char*> argv;
    for (const auto& a : args) argv.push_back(a.c_str());
    const auto help = svc::interpret_command_line(static_cast<int>(argv.size()), argv.data(), "1");
    std::set<std::string> flags;
    for (const auto& k : svc::config_keys()) {
        if (k.flag.empty()) continue;
        flags.insert(std::string(k.flag));
        EXPECT_NE(help.output.find(std::string(k.flag)), std::string::npos) << k.flag;
    }
    EXPECT_EQ(flags.size(), 8u);  // --camera --fps --expected-spacing-mm --torch-row --threads --*-listen --log-level
}

TEST(ConfigKeys, ReloadableKeysAreLogLevelSnapshotQualityAndRecording) {
    std::vector<std::string> reloadable;
    for (const auto& k : svc::config_keys()) {
        if (k.reloadable) reloadable.emplace_back(k.path);
    }
    EXPECT_EQ(reloadable, (std::vector<std::string>{"http.snapshot_quality", "recording.dir", "recording.on_invalid",
                                                    "recording.every_ms", "recording.min_interval_ms",
                                                    "recording.keep", "recording.sequences_dir",
                                                    "recording.pretrigger_s", "recording.pretrigger_mb",
                                                    "recording.max_seconds", "recording.sequence_on_invalid",
                                                    "recording.sequence_after_s", "recording.sequences_keep",
                                                    "recording.sequences_max_mb", "log_level"}));
}

}  // namespace

// The engine keys reach the detector the daemon builds (a key that parses but is never
// passed on would be a silent no-op for the installer).
TEST(ConfigKeys, EngineKeysReachTheDetector) {
    svc::ServiceConfig cfg;
    cfg.engine.expected_spacing_mm = 41;
    cfg.engine.spacing_sigma_rel = 0.2;
    cfg.engine.max_line_width_mm = 2.5;
    cfg.engine.max_bevel_width_mm = 17;
    const auto p = svc::make_pipeline_config(cfg);
    EXPECT_DOUBLE_EQ(p.detector.line_spacing_mm, 41);
    EXPECT_DOUBLE_EQ(p.detector.spacing_sigma_rel, 0.2);
    EXPECT_DOUBLE_EQ(p.detector.max_line_width_mm, 2.5);
    EXPECT_DOUBLE_EQ(p.detector.max_bevel_width_mm, 17);
}

// The lens distortion keys parse from YAML and reach the pipeline's camera, whose
// undistorter is active exactly when one of them is non-zero.
TEST(ConfigKeys, DistortionKeysReachThePipelinesCamera) {
    const svc::ServiceConfig cfg = svc::parse_config_yaml(
        "geometry:\n  k1: -0.25\n  k2: 0.06\n  p1: 0.0006\n  p2: -0.0004\n  k3: 0.001\n", "lens.yaml");
    EXPECT_NO_THROW(svc::validate(cfg));
    const auto p = svc::make_pipeline_config(cfg);
    EXPECT_DOUBLE_EQ(p.detector.camera.k1, -0.25);
    EXPECT_DOUBLE_EQ(p.detector.camera.k2, 0.06);
    EXPECT_DOUBLE_EQ(p.detector.camera.p1, 0.0006);
    EXPECT_DOUBLE_EQ(p.detector.camera.p2, -0.0004);
    EXPECT_DOUBLE_EQ(p.detector.camera.k3, 0.001);
    EXPECT_TRUE(svc::FrameUndistorter(p.detector.camera).active());
    const svc::ServiceConfig defaults;
    EXPECT_FALSE(svc::FrameUndistorter(svc::make_pipeline_config(defaults).detector.camera).active());
    EXPECT_THROW(svc::validate(svc::parse_config_yaml("geometry:\n  k1: .nan\n", "lens.yaml")), svc::ConfigError);
}
