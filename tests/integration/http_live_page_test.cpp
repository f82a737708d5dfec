// The live page in a real headless Chromium, against HttpServer with a fake
// /status and a small JPEG: tests/browser/live_page_check.sh proves the page
// fetched /status, loaded the snapshot and shows the numbers; the screenshot goes to
// ${SEAMTRACK_BIN_DIR}/../test-artifacts/. Fails when /usr/bin/chromium is missing
// (Debian chromium, installed by scripts/setup.sh).
#include "service/http/http_server.hpp"
#include "tests/support/temp_dir.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace {

namespace sh = seamtrack::service::http;
namespace fs = std::filesystem;

constexpr const char* kChromium = "/usr/bin/chromium";

std::string fake_status_json(bool valid, double age_ms = 12.0) {
    nlohmann::json h = nlohmann::json::array();
    for (int i = 0; i < 300; ++i) {  // 30 s at 10 Hz, an invalid gap in the middle
        const double t = -29.9 + 0.1 * i;
        const bool ok = valid && !(i >= 140 && i < 155);
        const double g = 18.0 + 0.04 * std::sin(t * 0.7) + 0.01 * std::sin(t * 5.0);
        nlohmann::json p = {{"t", t}, {"valid", ok}, {"confidence", ok ? 0.95 + 0.02 * std::sin(t) : 0.2}};
        p["groove_mm"] = ok ? nlohmann::json(g) : nlohmann::json(nullptr);
        p["calibration_mm"] = ok ? nlohmann::json(-17.0 + 0.005 * std::cos(t)) : nlohmann::json(nullptr);
        h.push_back(p);
    }
    nlohmann::json s = {
        {"version", "0.1.0"}, {"uptime_s", 3725.4}, {"mode", valid ? "tracking" : "lost"},
        {"valid", valid}, {"age_ms", age_ms}, {"frame_id", 123}, {"sequence", 456},
        {"groove", {{"offset_mm", valid ? nlohmann::json(18.012) : nlohmann::json(nullptr)}, {"confidence", 0.97}}},
        {"calibration", {{"offset_mm", valid ? nlohmann::json(-17.004) : nlohmann::json(nullptr)}, {"confidence", 0.95}}},
        {"spacing_mm", 35.016}, {"heading_deg", 0.1}, {"curvature_per_m", 0.0},
        {"fps", {{"camera", 100.0}, {"engine", 99.8}}},
        {"latency_ms", {{"last", 3.1}, {"p50", 3.0}, {"p99", 5.2}}},
        {"camera", {{"kind", "sim"}, {"description", "GigE 127.0.0.1 (fake)"}, {"state", "streaming"},
                    {"connected", true}, {"reconnects", 0}, {"frames", 1234}, {"dropped", 0}}},
        {"plc", {{"clients", 1}, {"enabled", true}}},
        {"engine", {{"stalled", false}, {"frames", 1200}, {"redetections", 3}}},
        {"history", h}};
    return s.dump();
}

std::string fake_jpeg() {
    cv::Mat img(360, 480, CV_8UC1, cv::Scalar(40));
    for (int y = 0; y < img.rows; ++y)
        for (int x = 0; x < img.cols; ++x) img.at<unsigned char>(y, x) = static_cast<unsigned char>(40 + (x + y) / 8);
    cv::line(img, {150, 0}, {160, 359}, cv::Scalar(230), 6);   // "groove"
    cv::line(img, {330, 0}, {325, 359}, cv::Scalar(200), 3);   // "calibration line"
    cv::putText(img, "fake snapshot", {20, 340}, cv::FONT_HERSHEY_SIMPLEX, 0.8, cv::Scalar(255), 2);
    std::vector<unsigned char> buf;
    cv::imencode(".jpg", img, buf, {cv::IMWRITE_JPEG_QUALITY, 80});
    return std::string(buf.begin(), buf.end());
}

struct FakeDaemon {
    // status_dies: /status answers twice after each load of the page, then 503.
    enum class Mode { kGood, kInvalid, kStatusDown, kStaleMeasurement, kStatusDies };
    explicit FakeDaemon(Mode m)
        : mode(m),
          status(fake_status_json(m != Mode::kInvalid, m == Mode::kStaleMeasurement ? 5000.0 : 12.0)),
          jpeg(fake_jpeg()),
          server(config(), [this](const sh::Request& r) { return handle(r); }) {
        server.start();
    }
    static sh::ServerConfig config() {
        sh::ServerConfig c;
        c.port = 0;
        return c;
    }
    sh::Response handle(const sh::Request& r) {
        sh::Response res;
        if (r.path == "/") {
            ++page_hits;
            status_since_page = 0;
            res.content_type = "text/html; charset=utf-8";
            res.body = sh::live_page_html();
        } else if (r.path == "/status") {
            ++status_hits;
            const int n = ++status_since_page;
            if (mode == Mode::kStatusDown || (mode == Mode::kStatusDies && n > 2)) {
                res.status = 503;
                res.body = "down\n";
            } else {
                res.content_type = "application/json";
                res.body = status;
            }
        } else if (r.path == "/snapshot.jpg") {
            ++snapshot_hits;
            res.content_type = "image/jpeg";
            res.body = jpeg;
        } else {
            res.status = 404;
            res.body = "not found\n";
        }
        return res;
    }
    std::string url() const { return "http://127.0.0.1:" + std::to_string(server.port()) + "/"; }

    Mode mode;
    std::string status, jpeg;
    std::atomic<int> page_hits{0}, status_hits{0}, snapshot_hits{0}, status_since_page{0};
    sh::HttpServer server;
};

fs::path artifacts_dir() {
    fs::path d = fs::path(SEAMTRACK_BIN_DIR) / ".." / "test-artifacts";
    fs::create_directories(d);
    return fs::weakly_canonical(d);
}

using seamtrack::test::slurp;

// Runs the browser check; returns its exit code (or -1).
int run_check(const std::string& url, const fs::path& png, const std::string& env = "", bool expect_fail = false) {
    const fs::path script = fs::path(SEAMTRACK_SOURCE_DIR) / "tests" / "browser" / "live_page_check.sh";
    if (expect_fail) std::printf("--- %s: the next check is expected to FAIL ---\n", png.filename().c_str());
    std::fflush(stdout);
    const std::string cmd = env + " timeout -k 5 150 bash '" + script.string() + "' '" + url + "' '" + png.string() + "'";
    const int rc = std::system(cmd.c_str());
    if (rc == -1 || !WIFEXITED(rc)) return -1;
    return WEXITSTATUS(rc);
}

class HttpLivePageBrowser : public ::testing::Test {
protected:
    void SetUp() override {
        ASSERT_EQ(::access(kChromium, X_OK), 0) << kChromium << " missing (Debian chromium, installed by scripts/setup.sh)";
    }
};

TEST_F(HttpLivePageBrowser, ShowsNumbersAndSnapshot) {
    FakeDaemon d(FakeDaemon::Mode::kGood);
    const fs::path png = artifacts_dir() / "live_page_fake.png";
    EXPECT_EQ(run_check(d.url(), png), 0) << "see " << png;
    EXPECT_EQ(d.page_hits.load(), 2);  // two Chromium runs: screenshot, DOM
    // Polling is paced (one /status per 500 ms, one image per ~333 ms, each after the
    // previous completed): in 2 x 4 s of virtual time no request storm.
    EXPECT_GE(d.status_hits.load(), 2);
    EXPECT_LE(d.status_hits.load(), 2 * (4000 / 500 + 4));
    EXPECT_GE(d.snapshot_hits.load(), 2);
    EXPECT_LE(d.snapshot_hits.load(), 2 * (4000 / 333 + 4));
    const std::string dom = slurp(artifacts_dir() / "live_page_fake.dom.html");
    EXPECT_NE(dom.find(">+18.012<"), std::string::npos);
    EXPECT_NE(dom.find(">-17.004<"), std::string::npos);
    EXPECT_NE(dom.find(">97 %<"), std::string::npos);
    EXPECT_NE(dom.find(">35.016<"), std::string::npos);
    EXPECT_NE(dom.find(">VALID<"), std::string::npos);
    EXPECT_NE(dom.find(">tracking<"), std::string::npos);
    EXPECT_NE(dom.find(">01:02:05<"), std::string::npos);  // uptime 3725 s
    EXPECT_GT(fs::file_size(png), 10000u);
    // Small screen (a phone or the panel PC next to the machine): same checks.
    EXPECT_EQ(run_check(d.url(), artifacts_dir() / "live_page_fake_small.png", "WINDOW_SIZE=400,860"), 0);
}

TEST_F(HttpLivePageBrowser, InvalidMeasurementShowsDashes) {
    FakeDaemon d(FakeDaemon::Mode::kInvalid);
    const fs::path png = artifacts_dir() / "live_page_fake_invalid.png";
    EXPECT_EQ(run_check(d.url(), png, "LIVE_PAGE_ALLOW_INVALID=1"), 0) << "see " << png;
    const std::string dom = slurp(artifacts_dir() / "live_page_fake_invalid.dom.html");
    EXPECT_NE(dom.find("id=\"groove-offset\" class=\"num\">\u2014<"), std::string::npos);
    EXPECT_NE(dom.find(">NOT VALID<"), std::string::npos);
    EXPECT_NE(dom.find(">lost<"), std::string::npos);
    // The strict check (no invalid allowed) must fail on this page.
    EXPECT_EQ(run_check(d.url(), artifacts_dir() / "live_page_fake_invalid_strict.png", "", true), 1);
}

TEST_F(HttpLivePageBrowser, StatusDownShowsNoData) {
    FakeDaemon d(FakeDaemon::Mode::kStatusDown);
    const fs::path png = artifacts_dir() / "live_page_fake_nodata.png";
    EXPECT_EQ(run_check(d.url(), png, "", true), 1) << "the check must fail without /status";
    EXPECT_GE(d.status_hits.load(), 1);
    const std::string dom = slurp(artifacts_dir() / "live_page_fake_nodata.dom.html");
    EXPECT_NE(dom.find("data-status=\"nodata\""), std::string::npos);
    EXPECT_NE(dom.find("NO DATA \u2014 service not answering"), std::string::npos);
    EXPECT_EQ(dom.find("data-status=\"ok\""), std::string::npos);
}

TEST_F(HttpLivePageBrowser, OldMeasurementIsNotShownAsCurrent) {
    FakeDaemon d(FakeDaemon::Mode::kStaleMeasurement);  // /status answers, age_ms = 5000
    const fs::path png = artifacts_dir() / "live_page_fake_stale.png";
    EXPECT_EQ(run_check(d.url(), png, "", true), 1);
    const std::string dom = slurp(artifacts_dir() / "live_page_fake_stale.dom.html");
    EXPECT_NE(dom.find("data-status=\"stale\""), std::string::npos);
    EXPECT_NE(dom.find("NO DATA \u2014 last measurement 5.0 s old"), std::string::npos);
    EXPECT_NE(dom.find(">NO DATA<"), std::string::npos);  // the VALID box
}

TEST_F(HttpLivePageBrowser, StatusThatStopsAnsweringIsFlagged) {
    FakeDaemon d(FakeDaemon::Mode::kStatusDies);  // two good answers per page load, then 503
    const fs::path png = artifacts_dir() / "live_page_fake_dies.png";
    EXPECT_EQ(run_check(d.url(), png, "", true), 1);
    const std::string dom = slurp(artifacts_dir() / "live_page_fake_dies.dom.html");
    EXPECT_NE(dom.find(">+18.012<"), std::string::npos);  // it had data (now greyed out) ...
    EXPECT_NE(dom.find("data-status=\"nodata\""), std::string::npos);  // ... and says it is gone
    EXPECT_NE(dom.find("NO DATA \u2014 service not answering"), std::string::npos);
    EXPECT_EQ(dom.find(">VALID<"), std::string::npos);
}

}  // namespace
