// The monitoring files in deploy/ against a real Prometheus (Debian's
// /usr/bin/prometheus, installed by scripts/setup.sh): it scrapes a test
// seamtrackd on the simulated camera (`seamtrack simcam` as its own process)
// with a scrape configuration derived from deploy/prometheus.yml (only the
// target changed: the test seamtrackd's HTTP port) and the rule file
// deploy/alerts.yml as shipped (its `for:` windows unchanged: the camera alert
// is checked pending, and firing once its 5 s have passed).
//  - a PLC polls and writes its heartbeat throughout, as in a cell;
//  - two scrapes: up == 1, a frame rate, result valid == 1, every rule loaded and healthy;
//  - every panel's PromQL in deploy/grafana-dashboard.json parses and returns
//    data on the healthy service ($instance as Grafana's variable query finds it),
//    and no alert is active on it;
//  - the camera process is killed: SeamtrackCameraDisconnected goes pending, then firing.
// 127.0.0.1 only; every wait bounded by one overall budget (60 s, 3x under a
// sanitizer); the children are killed and the temp folders removed even when
// an assertion fails (destructors).
#include <gtest/gtest.h>

#include <atomic>
#include <cctype>
#include <cstdio>
#include <fstream>
#include <functional>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "daemon_test_support.hpp"
#include "tests/support/gvcp_port.hpp"
#include "tests/support/temp_dir.hpp"

using namespace seamtrack::test;
using Steady = std::chrono::steady_clock;
using nlohmann::json;

namespace {

// The camera process (simulation, geometry) and the service (camera.source: its address) read the same file.
const char* const kConfig = R"(
camera: { source: 127.0.0.1 }
simulation: { frame_rate_hz: 30, ring_frames: 16, wobble_mm: 0, seed: 5, line_spacing_mm: 35, calibration_x_mm: -17 }
geometry: { focal_px: 1700, cx: 383.5, cy: 287.5, height_mm: 260, pitch_deg: 0, width: 768, height: 576 }
engine: { expected_spacing_mm: 35 }
)";

// One deadline for the whole test: every wait takes the smaller of its own bound and what is left.
class Budget {
public:
    explicit Budget(std::chrono::seconds total) : start_(Steady::now()), end_(start_ + total) {}
    std::chrono::milliseconds at_most(std::chrono::milliseconds bound) const {
        const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(end_ - Steady::now());
        return std::max(std::chrono::milliseconds(0), std::min(bound, left));
    }
    double elapsed_s() const { return std::chrono::duration<double>(Steady::now() - start_).count(); }

private:
    Steady::time_point start_, end_;
};

std::string read_text(const std::string& path) {
    std::ifstream in(path);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

std::string url_encode(const std::string& s) {
    static const char* const kHex = "0123456789ABCDEF";
    std::string out;
    for (const unsigned char c : s) {
        if (std::isalnum(c) || c == '-' || c == '_' || c == '.' || c == '~') {
            out += static_cast<char>(c);
        } else {
            out += '%';
            out += kHex[c >> 4];
            out += kHex[c & 15];
        }
    }
    return out;
}

// GET over HTTP/1.0 (Prometheus then sends no chunked encoding and closes): status and body,
// nullopt on no connection or no complete reply within 3 s.
struct Reply {
    int status = 0;
    std::string body;
};
std::optional<Reply> http_get(std::uint16_t port, const std::string& target) {
    http::Conn c(port);
    if (!c.ok() || !c.send("GET " + target + " HTTP/1.0\r\nHost: 127.0.0.1\r\n\r\n")) return std::nullopt;
    const auto deadline = Steady::now() + 3s;
    for (;;) {
        const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Steady::now());
        if (left.count() <= 0) return std::nullopt;
        const int n = c.read_some(left);
        if (n == 0) break;  // closed: the whole reply is in
        if (n < 0) return std::nullopt;
    }
    const std::string& raw = c.buffer();
    const auto sp = raw.find(' ');
    const auto body = raw.find("\r\n\r\n");
    if (sp == std::string::npos || body == std::string::npos) return std::nullopt;
    return Reply{std::atoi(raw.c_str() + sp + 1), raw.substr(body + 4)};
}

// A cell's PLC on a thread of its own until stop(): reads the whole map and writes
// a changing heartbeat every 50 ms (bounded: at most 100 s of it).
class PollingPlc {
public:
    explicit PollingPlc(std::uint16_t port) : thread_([this, port] { run(port); }) {}
    ~PollingPlc() { stop(); }
    PollingPlc(const PollingPlc&) = delete;
    PollingPlc& operator=(const PollingPlc&) = delete;
    void stop() {
        stop_ = true;
        if (thread_.joinable()) thread_.join();
    }
    long reads() const { return reads_.load(); }

private:
    void run(std::uint16_t port) {
        MockPlc plc(port);
        for (int i = 0; i < 2000 && !stop_; ++i) {
            if (plc.connected() || plc.connect()) {
                if (plc.read_all()) ++reads_;
                plc.write(protocol::reg::cmd_plc_heartbeat, static_cast<std::uint16_t>(i));
            }
            std::this_thread::sleep_for(50ms);
        }
    }
    std::atomic<bool> stop_{false};
    std::atomic<long> reads_{0};
    std::thread thread_;  // last: starts once the rest exists
};

// Prometheus on 127.0.0.1:port, its configuration and storage in `dir`.
struct Prometheus {
    std::uint16_t port = free_port();
    ChildProcess proc;

    // The API's JSON answer, or a discarded value (no reply, not JSON).
    json api(const std::string& target) const {
        const auto r = http_get(port, target);
        return r ? json::parse(r->body, nullptr, false) : json(json::value_t::discarded);
    }
    // An instant query: the result vector, or the error Prometheus gave in `error`.
    json query(const std::string& expr, std::string* error = nullptr) const {
        const json j = api("/api/v1/query?query=" + url_encode(expr));
        if (j.is_object() && j.value("status", "") == "success") return j["data"]["result"];
        if (error != nullptr) *error = j.is_object() ? j.value("error", "no error text") : "no JSON reply";
        return json::array();
    }
    // The first sample's value of an instant query; NaN when there is none.
    double value(const std::string& expr) const {
        const json r = query(expr);
        if (!r.is_array() || r.empty()) return std::nan("");
        return std::strtod(r[0]["value"][1].get<std::string>().c_str(), nullptr);
    }
    // The state of alert `name` ("pending", "firing"), "" when it is not active.
    std::string alert_state(const std::string& name) const {
        const json j = api("/api/v1/alerts");
        if (!j.is_object() || !j.contains("data")) return "";
        for (const auto& a : j["data"]["alerts"])
            if (a["labels"].value("alertname", "") == name) return a.value("state", "");
        return "";
    }
};

// A result vector with at least one sample that is a number (NaN, e.g. a quantile of no
// observations, is no data; +Inf is data).
bool has_data(const json& result) {
    if (!result.is_array()) return false;
    for (const auto& s : result)
        if (s.contains("value") && s["value"][1].get<std::string>() != "NaN") return true;
    return false;
}

// deploy/prometheus.yml with its one target pointed at the test seamtrackd, and
// deploy/alerts.yml beside it (rule_files are relative to the configuration).
void write_prometheus_config(const std::filesystem::path& dir, std::uint16_t seamtrackd_http_port) {
    const std::string deploy = source_dir() + "/deploy/";
    std::string cfg = read_text(deploy + "prometheus.yml");
    ASSERT_NE(cfg.find("scrape_interval: 1s"), std::string::npos) << "deploy/prometheus.yml: the job's 1 s scrapes";
    const std::string target = "\"127.0.0.1:8080\"";
    const auto at = cfg.find(target);
    ASSERT_NE(at, std::string::npos) << "deploy/prometheus.yml: target " << target << " not found";
    ASSERT_EQ(cfg.find(target, at + 1), std::string::npos) << "deploy/prometheus.yml: more than one target";
    cfg.replace(at, target.size(), "\"127.0.0.1:" + std::to_string(seamtrackd_http_port) + "\"");
    write_file((dir / "prometheus.yml").string(), cfg);
    std::filesystem::copy_file(deploy + "alerts.yml", dir / "alerts.yml");
}

void start_prometheus(Prometheus& p, const std::filesystem::path& dir, const Budget& budget) {
    ASSERT_EQ(std::system("command -v prometheus > /dev/null 2>&1"), 0)
        << "prometheus is not on PATH: the Debian package prometheus (scripts/setup.sh installs it)";
    p.proc.start({"prometheus", "--config.file=" + (dir / "prometheus.yml").string(),
                  "--storage.tsdb.path=" + (dir / "data").string(),
                  "--web.listen-address=127.0.0.1:" + std::to_string(p.port), "--log.level=info"},
                 (dir / "prometheus.log").string());
    ASSERT_TRUE(wait_for(
        [&] {
            const auto r = http_get(p.port, "/-/ready");
            return p.proc.running() && r && r->status == 200;
        },
        budget.at_most(20s), 100ms))
        << "prometheus not ready\n"
        << p.proc.log();
}

// Two scrapes of the healthy service: up, frame rates, result valid, the rules loaded and healthy.
void check_scrapes(const Prometheus& p, const Budget& budget) {
    double scrapes = 0;
    ASSERT_TRUE(wait_for(
        [&] {
            scrapes = p.value("count_over_time(up{job=\"seamtrack\"}[1m])");
            return scrapes >= 2;
        },
        budget.at_most(15s), 250ms))
        << "fewer than two scrapes\n"
        << p.proc.log();
    const double up = p.value("up{job=\"seamtrack\"}");
    const double engine_hz = p.value("seamtrack_frame_rate_hz{stage=\"engine\"}");
    const double camera_hz = p.value("seamtrack_frame_rate_hz{stage=\"camera\"}");
    const double valid = p.value("seamtrack_result_valid");
    const double samples = p.value("scrape_samples_scraped{job=\"seamtrack\"}");
    const double duration_ms = 1000 * p.value("scrape_duration_seconds{job=\"seamtrack\"}");
    std::printf(
        "[ prometheus ] scrapes=%.0f up=%.0f frame_rate engine=%.1f Hz camera=%.1f Hz result_valid=%.0f "
        "samples/scrape=%.0f scrape_duration=%.1f ms\n",
        scrapes, up, engine_hz, camera_hz, valid, samples, duration_ms);
    EXPECT_EQ(up, 1);
    EXPECT_GT(engine_hz, 0);
    EXPECT_GT(camera_hz, 0);
    EXPECT_EQ(valid, 1);

    const json rules = p.api("/api/v1/rules");
    ASSERT_TRUE(rules.is_object() && rules.contains("data")) << "GET /api/v1/rules";
    int n = 0;
    for (const auto& g : rules["data"]["groups"])
        for (const auto& r : g["rules"]) {
            ++n;
            EXPECT_NE(r.value("health", ""), "err") << r.value("name", "") << ": " << r.value("lastError", "");
        }
    std::printf("[ prometheus ] alert rules loaded from deploy/alerts.yml: %d\n", n);
    EXPECT_GE(n, 10);
}

// Every panel's expressions of the dashboard, $instance as Grafana's variable query
// (label_values(seamtrack_uptime_seconds, instance)) finds it.
void check_dashboard(const Prometheus& p, std::uint16_t seamtrackd_http_port) {
    const json j = p.api("/api/v1/label/instance/values?match[]=seamtrack_uptime_seconds");
    ASSERT_TRUE(j.is_object() && j.contains("data")) << "label values of instance";
    const std::string instance = "127.0.0.1:" + std::to_string(seamtrackd_http_port);
    ASSERT_EQ(j["data"], json::array({instance})) << "the dashboard's instance variable";

    const json dash = json::parse(read_text(source_dir() + "/deploy/grafana-dashboard.json"));
    std::vector<json> panels;
    const std::function<void(const json&)> collect = [&](const json& list) {
        for (const auto& panel : list) {
            if (panel.contains("targets") && !panel["targets"].empty()) panels.push_back(panel);
            if (panel.contains("panels")) collect(panel["panels"]);
        }
    };
    collect(dash["panels"]);
    int panels_with_data = 0, exprs = 0, exprs_with_data = 0;
    for (const auto& panel : panels) {
        bool all = true;
        for (const auto& t : panel["targets"]) {
            std::string expr = t.value("expr", "");
            for (const std::string var : {"${instance}", "$instance"})
                for (auto at = expr.find(var); at != std::string::npos; at = expr.find(var))
                    expr.replace(at, var.size(), instance);
            const std::string title = panel.value("title", "?");
            EXPECT_EQ(expr.find('$'), std::string::npos) << title << ": a variable the test does not know: " << expr;
            ++exprs;
            std::string error;
            const json result = p.query(expr, &error);
            EXPECT_TRUE(error.empty()) << title << ": " << expr << ": " << error;
            const bool data = has_data(result);
            EXPECT_TRUE(data) << "panel \"" << title << "\" has no data on a healthy service: " << expr << " -> "
                              << result.dump();
            std::printf("[ panel ] %-48s %2zu series, first %s\n", title.c_str(), result.size(),
                        result.empty() ? "-" : result[0]["value"][1].get<std::string>().c_str());
            exprs_with_data += data ? 1 : 0;
            all = all && data;
        }
        panels_with_data += all ? 1 : 0;
    }
    std::printf("[ prometheus ] panels with data %d / total %zu (expressions with data %d / %d)\n", panels_with_data,
                panels.size(), exprs_with_data, exprs);
    EXPECT_GE(panels.size(), 20u);
}

// The camera process killed: the camera alert pending, then firing after its `for: 5s`.
void check_camera_alert(const Prometheus& p, ChildProcess& camera, const Budget& budget) {
    const std::string alert = "SeamtrackCameraDisconnected";
    ASSERT_EQ(p.alert_state(alert), "") << "active before the camera was killed";
    const auto killed = Steady::now();
    camera.kill_now();
    std::string state;
    double pending_s = -1, firing_s = -1;
    wait_for(
        [&] {
            state = p.alert_state(alert);
            const double t = std::chrono::duration<double>(Steady::now() - killed).count();
            if (!state.empty() && pending_s < 0) pending_s = t;
            if (state == "firing" && firing_s < 0) firing_s = t;
            return firing_s >= 0;
        },
        budget.at_most(15s), 200ms);
    std::printf("[ prometheus ] camera killed: %s pending after %.1f s, firing after %.1f s (-1: not seen)\n",
                alert.c_str(), pending_s, firing_s);
    EXPECT_TRUE(state == "pending" || state == "firing") << alert << " state \"" << state << "\"\n" << p.proc.log();
    EXPECT_GE(pending_s, 0) << alert << " never went pending";
}

}  // namespace

TEST(PrometheusDeploy, RealPrometheusScrapesAlertsAndRunsEveryDashboardPanel) {
    const Budget budget(kSanitizerBuild ? 180s : 60s);
    // Destroyed last: the folders go once every child below is dead.
    TempDir dir("seamtrack-prometheus");
    struct RemoveDir {
        std::string path;
        ~RemoveDir() {
            std::error_code ec;
            if (!path.empty()) std::filesystem::remove_all(path, ec);
        }
    } daemon_dir;

    GvcpPortLock gvcp_lock;
    ASSERT_TRUE(wait_gvcp_port_free(10s)) << "UDP 127.0.0.1:3956 busy";
    write_file((dir.path / "seamtrack.yaml").string(), kConfig);
    auto camera =
        std::make_unique<ChildProcess>(std::vector<std::string>{bin_dir() + "/seamtrack", "simcam", "--config",
                                                                (dir.path / "seamtrack.yaml").string()},
                                       (dir.path / "camera.log").string());
    ASSERT_TRUE(wait_for([&] { return camera->log().find("serving") != std::string::npos; }, budget.at_most(15s)))
        << camera->log();
    Daemon d("prometheus-daemon", kConfig);
    daemon_dir.path = d.dir;
    MockPlc plc(d.modbus_port);
    ASSERT_NO_FATAL_FAILURE(wait_valid_result(d, plc));
    PollingPlc cell_plc(d.modbus_port);  // healthy means a PLC polling and writing its heartbeat, too

    ASSERT_NO_FATAL_FAILURE(write_prometheus_config(dir.path, d.http_port));
    Prometheus prom;
    ASSERT_NO_FATAL_FAILURE(start_prometheus(prom, dir.path, budget));
    ASSERT_NO_FATAL_FAILURE(check_scrapes(prom, budget));
    check_dashboard(prom, d.http_port);
    if (kTimingMeaningful) {  // SeamtrackFrameRateLow is about speed: not under a sanitizer
        const json alerts = prom.api("/api/v1/alerts");
        ASSERT_TRUE(alerts.is_object() && alerts.contains("data"));
        EXPECT_TRUE(alerts["data"]["alerts"].empty()) << "alerts on a healthy service: " << alerts.dump();
    }
    check_camera_alert(prom, *camera, budget);
    cell_plc.stop();
    EXPECT_GT(cell_plc.reads(), 0);

    const auto st = prom.proc.stop(SIGTERM, 5s);
    EXPECT_TRUE(st) << "prometheus did not stop on SIGTERM";
    const auto dst = d.proc.stop(SIGTERM, 10s);
    ASSERT_TRUE(dst);
    EXPECT_EQ(WEXITSTATUS(*dst), 0) << d.proc.log();
    std::printf("[ prometheus ] test run time %.1f s\n", budget.elapsed_s());
    if (kTimingMeaningful) {
        EXPECT_LT(budget.elapsed_s(), 60.0);
    }
}
