// `seamtrack calibrate` as a subprocess (the tool only: no camera, no network) on rendered checkerboard views written
// as PNG files (tests/support/calibration_scenes.hpp): the JSON line, the
// report, --write into an existing config (the rest of it kept), --print-board,
// and a refusal as exit status 2 with one stderr line naming the image.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "service/config/service_config.hpp"
#include "tests/support/calibration_scenes.hpp"
#include "tests/support/run_command.hpp"
#include "tests/support/temp_dir.hpp"

namespace fs = std::filesystem;

namespace {

const std::string kTool = std::string(SEAMTRACK_BIN_DIR) + "/seamtrack";

using seamtrack::test::slurp;

using Proc = seamtrack::test::CommandResult;

Proc run(const std::string& args, const fs::path& dir) {
    return seamtrack::test::run_command(kTool + " calibrate " + args, dir);
}

void write_views(const fs::path& dir) {
    fs::create_directories(dir);
    const auto views = seamtrack::test::render_calibration_views(seamtrack::test::calibration_camera(), 0.0, 0.0,
                                                                 seamtrack::test::calibration_placements());
    for (std::size_t i = 0; i < views.size(); ++i) {
        char name[32];
        std::snprintf(name, sizeof name, "%02zu.png", i);
        ASSERT_TRUE(cv::imwrite((dir / name).string(), views[i].gray));
    }
}

TEST(CalibrateCli, PrintsTheGeometryWritesTheReportAndTheConfigBlock) {
    seamtrack::test::TempDir tmp("seamtrack_calibcli");
    write_views(tmp.path / "shots");
    const fs::path cfg = tmp.path / "seamtrack.yaml";
    std::ofstream(cfg) << "# plant config\nengine:\n  expected_spacing_mm: 42\ngeometry:\n  focal_px: 1234\n"
                          "  pitch_deg: 3\nlog_level: \"debug\"\n";
    const Proc p = run((tmp.path / "shots").string() + " --board 9x6 --square-mm 15 --report " +
                           (tmp.path / "report").string() + " --write " + cfg.string(),
                       tmp.path);
    ASSERT_EQ(p.status, 0) << p.err;
    EXPECT_EQ(p.err, "");  // not a terminal: no progress
    const auto j = nlohmann::json::parse(p.out);
    for (const char* k : {"focal_px", "fx", "fy", "cx", "cy", "dist", "height_mm", "pitch_deg", "roll_deg", "yaw_deg",
                          "rms_px", "views"})
        EXPECT_TRUE(j.contains(k)) << k;
    EXPECT_NEAR(j["focal_px"].get<double>(), 900.0, 4.5);
    EXPECT_EQ(j["dist"].size(), 5u);
    EXPECT_EQ(j["views"].get<std::size_t>(), seamtrack::test::calibration_placements().size());
    for (const char* f : {"report.json", "report.txt", "view_01.png", "view_12.png", "view_20.png"})
        EXPECT_TRUE(fs::exists(tmp.path / "report" / f)) << f;
    const auto report = nlohmann::json::parse(slurp(tmp.path / "report" / "report.json"));
    EXPECT_EQ(report["per_view"].size(), seamtrack::test::calibration_placements().size());

    const seamtrack::service::ServiceConfig c = seamtrack::service::load_config_file(cfg.string());
    EXPECT_NO_THROW(seamtrack::service::validate(c));
    EXPECT_NEAR(c.geometry.focal_px, j["focal_px"].get<double>(), 1e-9);
    EXPECT_NEAR(c.geometry.k1, j["dist"][0].get<double>(), 1e-12);
    EXPECT_NEAR(c.geometry.pitch_deg, j["pitch_deg"].get<double>(), 1e-9);
    EXPECT_EQ(c.geometry.width, 768);
    EXPECT_EQ(c.engine.expected_spacing_mm, 42);  // the rest of the file as it was
    EXPECT_EQ(c.log_level, "debug");
    EXPECT_NE(slurp(cfg).find("# plant config"), std::string::npos);
}

TEST(CalibrateCli, RefusesAViewWithoutTheBoardWithExitStatus2AndOneLine) {
    seamtrack::test::TempDir tmp("seamtrack_calibcli");
    write_views(tmp.path / "shots");
    ASSERT_TRUE(cv::imwrite((tmp.path / "shots" / "05.png").string(), cv::Mat(576, 768, CV_8UC1, cv::Scalar(90))));
    const Proc p =
        run((tmp.path / "shots").string() + " --board 9x6 --square-mm 15 --write " + (tmp.path / "out.yaml").string(),
            tmp.path);
    EXPECT_EQ(p.status, 2);
    EXPECT_EQ(p.out, "");
    EXPECT_EQ(std::count(p.err.begin(), p.err.end(), '\n'), 1) << p.err;
    EXPECT_NE(p.err.find("seamtrack calibrate: error: no 9x6 board found in "), std::string::npos) << p.err;
    EXPECT_NE(p.err.find("05.png"), std::string::npos) << p.err;
    EXPECT_FALSE(fs::exists(tmp.path / "out.yaml"));
}

TEST(CalibrateCli, PrintsABoard) {
    seamtrack::test::TempDir tmp("seamtrack_calibcli");
    const Proc p = run("--print-board " + (tmp.path / "b.svg").string() + " --board 7x5 --square-mm 25", tmp.path);
    ASSERT_EQ(p.status, 0) << p.err;
    const std::string svg = slurp(tmp.path / "b.svg");
    EXPECT_NE(svg.find("width=\"250mm\""), std::string::npos);
    EXPECT_NE(svg.find("--board 7x5 --square-mm 25"), std::string::npos);
}

}  // namespace
