// `seamtrack calibrate --grab N` as a child process, taking rendered checkerboard
// views (tests/support/calibration_scenes.hpp: a known camera, the board flat on
// the plate in view 0, tilted in the others) from real camera sources built by
// seamtrackd's source factory from a config file: a file: source playing a
// dataset-format folder of them, and the simulated GigE camera in its own process
// (`seamtrack simcam --images`, GVCP/GVSP on 127.0.0.1). Each view lasts
// kRepeat frames of the source and the tool grabs one frame per view, so grabbed
// frame k is view k: it must recover the camera within the calibrate tests' bounds, save
// the frames it took, and refuse (exit 2, one line) what it cannot use.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "daemon_test_support.hpp"
#include "tests/support/calibration_scenes.hpp"
#include "tests/support/gvcp_port.hpp"
#include "tests/support/run_command.hpp"
#include "tests/support/temp_dir.hpp"

using namespace seamtrack;
using namespace seamtrack::test;

namespace {

constexpr int kRepeat = 4;                          // source frames per view
constexpr int kFps = 20;                            // the sources' rate: a view lasts 200 ms
constexpr int kIntervalMs = kRepeat * 1000 / kFps;  // --grab-interval-ms: one view per grab
const std::string kBoard = " --board 9x6 --square-mm 15";

using seamtrack::test::slurp;

using Proc = seamtrack::test::CommandResult;

// `seamtrack calibrate ARGS` with stdout and stderr apart (stderr not a terminal:
// no progress), killed after 120 s.
Proc calibrate(const std::string& args, const fs::path& dir) {
    return seamtrack::test::run_command("timeout -k 5 120 " + bin_dir() + "/seamtrack calibrate " + args, dir);
}

// The calibration tests' 20 views (no roll, no yaw), rendered and written once.
struct Views {
    TempDir dir{"seamtrack_calibgrab_views"};
    std::vector<cv::Mat> images;
    std::vector<fs::path> files;
};
const Views& views() {
    static const std::unique_ptr<Views> v = [] {
        auto out = std::make_unique<Views>();
        for (auto& view : render_calibration_views(calibration_camera(), 0.0, 0.0, calibration_placements())) {
            out->files.push_back(out->dir.path / view.name);
            EXPECT_TRUE(cv::imwrite(out->files.back().string(), view.gray));
            out->images.push_back(view.gray);
        }
        return out;
    }();
    return *v;
}

// Source frames of the views: frame n shows view (n + 1) / kRepeat (view 0 one
// frame short), so grab k, due kRepeat frames after grab k - 1 and taking frame
// k * kRepeat or the next, lands inside view k with a frame or two to spare
// either way (a source a little late under load, a first frame a little slow).
std::size_t source_frames() { return views().files.size() * kRepeat - 1; }

// `dir`/<prefix><n>.png for n = 0 .. source_frames() - 1, each a link to its view's file.
void link_repeated(const fs::path& dir, const std::string& prefix) {
    fs::create_directories(dir);
    const Views& v = views();
    for (std::size_t n = 0; n < source_frames(); ++n) {
        char name[32];
        std::snprintf(name, sizeof name, "%06zu.png", n);
        fs::create_symlink(v.files[(n + 1) / kRepeat], dir / (prefix + name));
    }
}

// A dataset folder (tests/data/datasets/FORMAT.md) of the views: meta.json
// (the frame size and a nominal camera; no truth needed to play it) and frames/.
fs::path write_dataset(const fs::path& dir) {
    link_repeated(dir / "frames", "");
    const std::size_t frames = source_frames();
    std::ofstream(dir / "meta.json") << R"({"format": "seam-dataset/1", "name": "checkerboards", "width": 768,
 "height": 576, "fps": 20, "frames": )"
                                     << frames << R"(, "rows": [575], "lines": ["calibration", "groove"],
 "camera": {"focal_px": 900, "cx": 383.5, "cy": 287.5, "height_mm": 300, "pitch_deg": 12},
 "line_spacing_mm": 35, "ref_row": 575, "mm_per_px_at_ref": 0.3})";
    return dir;
}

// Which view a saved frame is (pixel for pixel), -1 if none.
int view_of(const fs::path& png) {
    const cv::Mat g = cv::imread(png.string(), cv::IMREAD_GRAYSCALE);
    const Views& v = views();
    for (std::size_t i = 0; i < v.images.size(); ++i)
        if (!g.empty() && g.size() == v.images[i].size() && cv::norm(g, v.images[i], cv::NORM_INF) == 0)
            return static_cast<int>(i);
    return -1;
}

std::string frame_name(int k) {
    char name[32];
    std::snprintf(name, sizeof name, "grab_%02d.png", k);
    return name;
}

// A successful grab of all 20 views into grab_dir: the figures, the saved frames, the report.
void expect_recovered(const Proc& p, const fs::path& grab_dir, const fs::path& report, const char* via) {
    ASSERT_EQ(p.status, 0) << p.err;
    EXPECT_EQ(p.err, "");  // not a terminal: no progress
    const auto j = nlohmann::json::parse(p.out);
    const vision::CameraGeometry t = calibration_camera();
    const double f = j["focal_px"], cx = j["cx"], cy = j["cy"], k1 = j["dist"][0], h = j["height_mm"],
                 pitch = j["pitch_deg"], rms = j["rms_px"];
    std::printf(
        "[ measured ] %s: focal %.2f -> %.2f (%.3f%%), cx %.2f -> %.2f, cy %.2f -> %.2f, k1 %.4f -> %.4f "
        "(%.2f%%), height %.2f -> %.2f mm, pitch %.3f -> %.3f deg, rms %.3f px, %.1f s\n",
        via, t.focal_px, f, 100 * (f - t.focal_px) / t.focal_px, t.cx, cx, t.cy, cy, t.k1, k1, 100 * (k1 - t.k1) / t.k1,
        t.height_mm, h, t.pitch_deg, pitch, rms, p.seconds);
    EXPECT_NEAR(f, t.focal_px, 0.005 * t.focal_px);
    EXPECT_NEAR(cx, t.cx, 2.0);
    EXPECT_NEAR(cy, t.cy, 2.0);
    EXPECT_NEAR(k1, t.k1, 0.1 * std::abs(t.k1));
    EXPECT_NEAR(h, t.height_mm, 1.0);
    EXPECT_NEAR(pitch, t.pitch_deg, 0.2);
    const int n = static_cast<int>(views().files.size());
    EXPECT_EQ(j["views"].get<int>(), n);
    EXPECT_EQ(j["grab_dir"].get<std::string>(), grab_dir.string());
    EXPECT_EQ(j["plate_view"].get<std::string>(), (grab_dir / "grab_01.png").string());

    // The saved frames are the views as the camera delivered them, the first the plate view.
    std::set<int> distinct;
    std::string order;
    for (int k = 1; k <= n; ++k) {
        const fs::path png = grab_dir / frame_name(k);
        ASSERT_TRUE(fs::exists(png)) << png;
        const int v = view_of(png);
        EXPECT_GE(v, 0) << png << " is none of the views";
        distinct.insert(v);
        if (k > 1) order += ' ';
        order += std::to_string(v);
    }
    std::printf("[ measured ] %s: grabbed views %s\n", via, order.c_str());
    EXPECT_EQ(view_of(grab_dir / "grab_01.png"), 0) << "the first frame is the plate view";
    EXPECT_GE(distinct.size(), static_cast<std::size_t>(n - 2)) << order;
    const auto rep = nlohmann::json::parse(slurp(report / "report.json"));
    EXPECT_EQ(rep["plate_view"].get<std::string>(), (grab_dir / "grab_01.png").string());
    EXPECT_EQ(rep["per_view"][4]["name"].get<std::string>(), (grab_dir / "grab_05.png").string());
}

// `dir` with `n` plain grey frames of the views' size (for tests that need images, not a board).
fs::path write_blank(const fs::path& dir, int n) {
    fs::create_directories(dir);
    for (int i = 0; i < n; ++i) {
        char name[16];
        std::snprintf(name, sizeof name, "b%d.png", i);
        EXPECT_TRUE(cv::imwrite((dir / name).string(), cv::Mat(576, 768, CV_8UC1, cv::Scalar(90 + i))));
    }
    return dir;
}

std::size_t lines(const std::string& s) { return static_cast<std::size_t>(std::count(s.begin(), s.end(), '\n')); }

}  // namespace

TEST(CalibrateGrab, FromAFileSourceDatasetRecoversTheCameraAndSavesTheFrames) {
    TempDir tmp("seamtrack_calibgrab");
    const fs::path ds = write_dataset(tmp.path / "dataset");
    std::ofstream(tmp.path / "seamtrack.yaml")
        << "camera: {source: \"file:" << ds.string() << "\", frame_rate_hz: " << kFps << "}\n";
    const Proc p = calibrate("--grab 20 --config " + (tmp.path / "seamtrack.yaml").string() + " --grab-interval-ms " +
                                 std::to_string(kIntervalMs) + " --grab-dir " + (tmp.path / "grabbed").string() +
                                 " --report " + (tmp.path / "report").string() + kBoard,
                             tmp.path);
    expect_recovered(p, tmp.path / "grabbed", tmp.path / "report", "file: dataset");
    EXPECT_LT(p.seconds, 60);

    // The saved folder repeats the run offline: the same figures.
    const Proc again = calibrate((tmp.path / "grabbed").string() + kBoard, tmp.path);
    ASSERT_EQ(again.status, 0) << again.err;
    EXPECT_EQ(nlohmann::json::parse(again.out)["focal_px"], nlohmann::json::parse(p.out)["focal_px"]);
}

TEST(CalibrateGrab, FromTheSimulatedGigECameraRecoversTheCamera) {
    TempDir tmp("seamtrack_calibgrab");
    link_repeated(tmp.path / "served", "view_");
    // One file for the camera process (simulation, frame size) and the tool (camera.source).
    const fs::path cfg = tmp.path / "camera.yaml";
    std::ofstream(cfg) << "camera: {source: 127.0.0.1}\nsimulation: {frame_rate_hz: " << kFps << "}\n";
    GvcpPortLock lock;
    ASSERT_TRUE(wait_gvcp_port_free()) << "GVCP port 3956 busy on 127.0.0.1";
    ChildProcess camera(
        {bin_dir() + "/seamtrack", "simcam", "--config", cfg.string(), "--images", (tmp.path / "served").string()},
        (tmp.path / "simcam.log").string());
    ASSERT_TRUE(wait_for([&] { return camera.log().find("serving") != std::string::npos; }, 15s)) << camera.log();
    const Proc p = calibrate("--grab 20 --config " + cfg.string() + " --grab-interval-ms " +
                                 std::to_string(kIntervalMs) + " --grab-dir " + (tmp.path / "grabbed").string() +
                                 " --report " + (tmp.path / "report").string() + kBoard,
                             tmp.path);
    expect_recovered(p, tmp.path / "grabbed", tmp.path / "report", "simulated GigE");
    const auto st = camera.stop(SIGTERM, 10s);
    ASSERT_TRUE(st) << "seamtrack simcam did not stop on SIGTERM";
    EXPECT_EQ(WEXITSTATUS(*st), 0) << camera.log();
}

TEST(CalibrateGrab, RefusesAnUnreachableCameraWithExitStatus2AndOneLine) {
    TempDir tmp("seamtrack_calibgrab");
    GvcpPortLock lock;
    ASSERT_TRUE(wait_gvcp_port_free()) << "GVCP port 3956 busy on 127.0.0.1: a camera is serving there";
    const Proc p = calibrate("--grab 6 --camera 127.0.0.1 --grab-dir " + (tmp.path / "g").string() + kBoard, tmp.path);
    EXPECT_EQ(p.status, 2) << p.err;
    EXPECT_EQ(p.out, "");
    EXPECT_EQ(lines(p.err), 1u) << p.err;
    EXPECT_EQ(p.err.rfind("seamtrack calibrate: error: cannot open camera 127.0.0.1: no answer to GVCP discovery (", 0),
              0u)
        << p.err;
    EXPECT_LT(p.seconds, 10);
    EXPECT_FALSE(fs::exists(tmp.path / "g")) << "nothing written";
}

TEST(CalibrateGrab, RefusesBadArgumentsBeforeOpeningTheCamera) {
    TempDir tmp("seamtrack_calibgrab");
    const std::string images = write_blank(tmp.path / "images", 5).string();
    const Proc both = calibrate("--grab 20 " + images + kBoard, tmp.path);
    EXPECT_EQ(both.status, 2);
    EXPECT_EQ(lines(both.err), 1u) << both.err;
    EXPECT_NE(both.err.find("error: give IMAGES or --grab N, not both"), std::string::npos) << both.err;

    const Proc few = calibrate("--grab 3 --camera file:" + images + kBoard, tmp.path);
    EXPECT_EQ(few.status, 2);
    EXPECT_NE(few.err.find("error: --grab 3: calibration needs at least 5 views"), std::string::npos) << few.err;

    const Proc alone = calibrate(images + " --camera 127.0.0.1" + kBoard, tmp.path);
    EXPECT_EQ(alone.status, 2);
    EXPECT_NE(alone.err.find("error: --camera goes with --grab N"), std::string::npos) << alone.err;

    const Proc full = calibrate("--grab 5 --camera file:" + images + " --grab-dir " + images + kBoard, tmp.path);
    EXPECT_EQ(full.status, 2);
    EXPECT_NE(full.err.find("already holds images"), std::string::npos) << full.err;

    const Proc plate = calibrate("--grab 5 --camera file:" + images + " --plate-view 9" + kBoard, tmp.path);
    EXPECT_EQ(plate.status, 2);
    EXPECT_NE(plate.err.find("--plate-view 9 is not one of the grabbed frames (a file name, or a number from 1 to 5)"),
              std::string::npos)
        << plate.err;
}

// A GigE camera that switches to another pixel format behind the tool's back
// (`seamtrack simcam --fault wrong-format`: its PixelFormat register written
// once a second from 3 s on, while the tool grabs a frame every 500 ms): the
// GigE source drops those buffers, and the tool refuses at the first one.
TEST(CalibrateGrab, RefusesAGigECameraSendingAnotherPixelFormat) {
    TempDir tmp("seamtrack_calibgrab");
    const fs::path cfg = tmp.path / "camera.yaml";
    std::ofstream(cfg) << "camera: {source: 127.0.0.1}\nsimulation: {frame_rate_hz: " << kFps << "}\n";
    GvcpPortLock lock;
    ASSERT_TRUE(wait_gvcp_port_free()) << "GVCP port 3956 busy on 127.0.0.1";
    ChildProcess camera({bin_dir() + "/seamtrack", "simcam", "--config", cfg.string(), "--images",
                         write_blank(tmp.path / "served", 4).string(), "--fault", "wrong-format", "--fault-start-ms",
                         "3000", "--fault-period-ms", "1000", "--fault-duration-ms", "500"},
                        (tmp.path / "simcam.log").string());
    ASSERT_TRUE(wait_for([&] { return camera.log().find("serving") != std::string::npos; }, 15s)) << camera.log();
    const Proc p = calibrate("--grab 40 --config " + cfg.string() + " --grab-interval-ms 500 --grab-dir " +
                                 (tmp.path / "g").string() + kBoard,
                             tmp.path);
    std::printf("[ measured ] refused after %.1f s: %s", p.seconds, p.err.c_str());
    EXPECT_EQ(p.status, 2) << p.err;
    EXPECT_EQ(lines(p.err), 1u) << p.err;
    EXPECT_EQ(p.err.rfind("seamtrack calibrate: error: camera 127.0.0.1 sent a frame that cannot be used: unexpected "
                          "frame 768x576 format 0x01080009",
                          0),
              0u)
        << p.err;
    EXPECT_LT(p.seconds, 15);
}

// The existing refusals apply to grabbed frames and name the saved file.
TEST(CalibrateGrab, RefusesAGrabbedFrameWithoutABoardNamingTheSavedFile) {
    TempDir tmp("seamtrack_calibgrab");
    const fs::path shots = tmp.path / "shots";
    fs::create_directories(shots);
    for (int i = 0; i < 6; ++i) {
        char name[16];
        std::snprintf(name, sizeof name, "v%d.png", i);
        const fs::path to = shots / name;
        if (i == 2) {
            ASSERT_TRUE(cv::imwrite(to.string(), cv::Mat(576, 768, CV_8UC1, cv::Scalar(90))));
        } else {
            fs::create_symlink(views().files[static_cast<std::size_t>(i)], to);
        }
    }
    // A plain image folder at 10 frames a second, a frame per grab (no pause).
    const Proc p = calibrate("--grab 6 --camera file:" + shots.string() + " --grab-interval-ms 0 --grab-dir " +
                                 (tmp.path / "g").string() + kBoard,
                             tmp.path);
    EXPECT_EQ(p.status, 2);
    EXPECT_EQ(lines(p.err), 1u) << p.err;
    const std::string saved = (tmp.path / "g" / "grab_03.png").string();
    EXPECT_NE(p.err.find("error: no 9x6 board found in " + saved), std::string::npos) << p.err;
    EXPECT_TRUE(fs::exists(saved));
}

TEST(CalibrateGrab, RefusesAFrameOfTheWrongSize) {
    TempDir tmp("seamtrack_calibgrab");
    fs::create_directories(tmp.path / "small");
    ASSERT_TRUE(cv::imwrite((tmp.path / "small" / "a.png").string(), cv::Mat(480, 640, CV_8UC1, cv::Scalar(9))));
    const Proc p = calibrate(
        "--grab 5 --camera file:" + (tmp.path / "small").string() + " --grab-dir " + (tmp.path / "g").string() + kBoard,
        tmp.path);
    EXPECT_EQ(p.status, 2);
    EXPECT_EQ(lines(p.err), 1u) << p.err;
    EXPECT_NE(p.err.find("error: frame 1 from camera file:" + (tmp.path / "small").string() +
                         " is 640x480, expected 768x576 8-bit grey (geometry.width x geometry.height"),
              std::string::npos)
        << p.err;
}

TEST(CalibrateGrab, RefusesWhenNoFrameComesInTime) {
    TempDir tmp("seamtrack_calibgrab");
    const std::string images = write_blank(tmp.path / "images", 5).string();
    // One frame every 10 s, a 1.5 s timeout: the first frame comes at once, the second too late.
    std::ofstream(tmp.path / "slow.yaml") << "camera: {source: \"file:" << images << "\", frame_rate_hz: 0.1}\n";
    const Proc p =
        calibrate("--grab 5 --config " + (tmp.path / "slow.yaml").string() +
                      " --grab-interval-ms 0 --grab-timeout-ms 1500 --grab-dir " + (tmp.path / "g").string() + kBoard,
                  tmp.path);
    EXPECT_EQ(p.status, 2);
    EXPECT_EQ(lines(p.err), 1u) << p.err;
    const std::string refusal = "error: no frame from camera file:" + images + " within 1500 ms (";
    EXPECT_NE(p.err.find(refusal), std::string::npos) << p.err;
    // Under a sanitizer, starting the tool and decoding the first PNG can take the
    // whole timeout (seen under TSan: "0 of 5"); the refusal is what is tested.
    if (kTimingMeaningful) {
        EXPECT_NE(p.err.find(refusal + "1 of 5 grabbed, state streaming"), std::string::npos) << p.err;
    } else {
        EXPECT_TRUE(p.err.find(refusal + "1 of 5 grabbed") != std::string::npos ||
                    p.err.find(refusal + "0 of 5 grabbed") != std::string::npos)
            << p.err;
    }
    EXPECT_LT(p.seconds, 10);
}
