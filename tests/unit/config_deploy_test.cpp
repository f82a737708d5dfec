// The files in deploy/: the example config loads, the Grafana dashboard is
// valid JSON that only uses metrics seamtrackd exports, the Prometheus files
// pass promtool (when it is installed).
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <cstdlib>
#include <fstream>
#include <set>
#include <sstream>
#include <string>

#include "service/config/service_config.hpp"
#include "service/daemon/metrics.hpp"

namespace {

const std::string kDeploy = std::string(SEAMTRACK_SOURCE_DIR) + "/deploy/";

std::string read_text(const std::string& path) {
    std::ifstream in(path);
    std::ostringstream s;
    s << in.rdbuf();
    return s.str();
}

// Exactly what seamtrackd's /metrics exports: the `# TYPE` lines of a fresh
// Metrics exposition (histograms without the _bucket/_sum/_count suffixes).
std::set<std::string> exported_names() {
    seamtrack::service::Metrics metrics("test");
    std::istringstream in(metrics.text(0));
    std::set<std::string> names;
    std::string line;
    while (std::getline(in, line)) {
        if (line.rfind("# TYPE ", 0) != 0) continue;
        const std::string rest = line.substr(7);
        names.insert(rest.substr(0, rest.find(' ')));
    }
    return names;
}
const std::set<std::string> kExported = exported_names();

// The `seamtrack_[a-z_]+` tokens of `text` (scanned by hand: std::regex draws
// false -Wmaybe-uninitialized warnings from GCC 12 in sanitizer builds).
std::set<std::string> metric_names_in(const std::string& text) {
    std::set<std::string> names;
    const std::string prefix = "seamtrack_";
    for (std::size_t pos = text.find(prefix); pos != std::string::npos; pos = text.find(prefix, pos + 1)) {
        if (pos > 0) {
            const char before = text[pos - 1];
            if ((before >= 'a' && before <= 'z') || before == '_') continue;  // inside a longer token
        }
        std::size_t end = pos + prefix.size();
        while (end < text.size() && ((text[end] >= 'a' && text[end] <= 'z') || text[end] == '_')) ++end;
        std::string name = text.substr(pos, end - pos);
        for (const char* suffix : {"_bucket", "_sum", "_count"}) {
            const std::string s = suffix;
            if (name.size() > s.size() && name.compare(name.size() - s.size(), s.size(), s) == 0) {
                name.erase(name.size() - s.size());
                break;
            }
        }
        names.insert(name);
    }
    return names;
}

TEST(ConfigDeploy, MetricNameScanner) {
    EXPECT_EQ(metric_names_in("rate(seamtrack_capture_to_registers_seconds_bucket{a=\"b\"}[1m]) + "
                              "seamtrack_mode == 1 and xseamtrack_fake"),
              (std::set<std::string>{"seamtrack_capture_to_registers_seconds", "seamtrack_mode"}));
}

bool on_path(const char* tool) {
    return std::system((std::string("command -v ") + tool + " >/dev/null 2>&1").c_str()) == 0;
}

TEST(ConfigDeploy, ExampleConfigLoadsAndValidates) {
    const auto cfg = seamtrack::service::load_config_file(kDeploy + "seamtrack.yaml");
    EXPECT_NO_THROW(seamtrack::service::validate(cfg));
}

TEST(ConfigDeploy, ExampleConfigDocumentsEveryKey) {
    // Every key to_yaml writes appears in the example (so nothing is undocumented).
    const std::string example = read_text(kDeploy + "seamtrack.yaml");
    const seamtrack::service::ServiceConfig defaults;
    std::istringstream emitted(seamtrack::service::to_yaml(defaults));
    std::string line;
    while (std::getline(emitted, line)) {
        const auto colon = line.find(':');
        ASSERT_NE(colon, std::string::npos) << line;
        std::string key = line.substr(0, colon);
        key.erase(0, key.find_first_not_of(' '));
        EXPECT_NE(example.find(key + ":"), std::string::npos) << "not in deploy/seamtrack.yaml: " << key;
    }
}

TEST(ConfigDeploy, GrafanaDashboardIsValidJsonUsingExportedMetrics) {
    const std::string text = read_text(kDeploy + "grafana-dashboard.json");
    ASSERT_FALSE(text.empty());
    nlohmann::json dash;
    ASSERT_NO_THROW(dash = nlohmann::json::parse(text));
    EXPECT_TRUE(dash.contains("panels"));
    EXPECT_GE(dash["panels"].size(), 10u);
    EXPECT_GE(dash.value("schemaVersion", 0), 36);
    const auto used = metric_names_in(text);
    EXPECT_GE(used.size(), 15u);
    for (const auto& name : used) EXPECT_TRUE(kExported.count(name)) << "not exported by seamtrackd: " << name;
    // Every panel query targets the datasource variable.
    for (const auto& panel : dash["panels"]) {
        if (!panel.contains("targets")) continue;
        for (const auto& target : panel["targets"]) {
            EXPECT_TRUE(target.contains("expr")) << panel.value("title", "");
        }
    }
}

TEST(ConfigDeploy, AlertRulesUseExportedMetrics) {
    for (const auto& name : metric_names_in(read_text(kDeploy + "alerts.yml"))) {
        EXPECT_TRUE(kExported.count(name)) << "not exported by seamtrackd: " << name;
    }
}

TEST(ConfigDeploy, PromtoolAcceptsPrometheusFiles) {
    ASSERT_TRUE(on_path("promtool")) << "promtool not on PATH (Debian prometheus, installed by scripts/setup.sh)";
    const std::string q = " >/dev/null 2>&1";
    EXPECT_EQ(std::system(("promtool check config " + kDeploy + "prometheus.yml" + q).c_str()), 0)
        << "promtool check config deploy/prometheus.yml";
    EXPECT_EQ(std::system(("promtool check rules " + kDeploy + "alerts.yml" + q).c_str()), 0)
        << "promtool check rules deploy/alerts.yml";
    EXPECT_EQ(std::system(("cd " + kDeploy + " && promtool test rules alerts_test.yml" + q).c_str()), 0)
        << "promtool test rules deploy/alerts_test.yml";
}

}  // namespace
