// The maintenance page of a running seamtrackd (simulated camera), loaded in
// Debian's headless Chromium: the page must have fetched /status, loaded the
// snapshot and show the offsets as numbers. The screenshot is kept in
// build/test-artifacts/live_page.png.
#include <gtest/gtest.h>

#include "daemon_test_support.hpp"

using namespace seamtrack::test;

TEST(SeamtrackdLivePage, HeadlessChromiumShowsSnapshotAndNumbers) {
    ASSERT_EQ(::access("/usr/bin/chromium", X_OK), 0)
        << "Debian's chromium is needed for this test (scripts/setup.sh installs it)";
    // This checks the page, not the engine's speed: under a sanitizer, with
    // Chromium busy on the other core, results went stale (older than the
    // default 200 ms) and the page rightly showed dashes, so allow 2 s there.
    std::string yaml = "camera: {source: sim}\nsimulation: {frame_rate_hz: 25, ring_frames: 24}\n";
    if (!kTimingMeaningful) yaml += "modbus: {stale_limit_ms: 2000}\n";
    Daemon d("livepage", yaml);
    ASSERT_TRUE(d.wait_http(20s)) << d.proc.log();
    ASSERT_TRUE(wait_for(
        [&] {
            auto s = d.get("/status");
            return s && s->body.find("\"valid\":true") != std::string::npos;
        },
        20s, 100ms))
        << d.proc.log();
    const std::string png = artifact_dir() + "/live_page.png";
    const std::string cmd = "timeout 120 " + source_dir() + "/tests/browser/live_page_check.sh http://127.0.0.1:" +
                            std::to_string(d.http_port) + "/ " + png;
    const int rc = std::system(cmd.c_str());
    EXPECT_EQ(rc, 0) << cmd << "\n" << d.proc.log();
    EXPECT_TRUE(fs::exists(png));
    std::printf("[ artifact ] %s\n", png.c_str());
    const auto st = d.proc.stop(SIGTERM, 10s);
    ASSERT_TRUE(st);
    EXPECT_EQ(WEXITSTATUS(*st), 0);
}
