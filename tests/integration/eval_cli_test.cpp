// `seamtrack eval` / `score` / `synth` as subprocesses: scores must agree with
// the reference score.py (tests/data/datasets/score.py, a copy of the shared
// one), and bad input must end in exit status 2 with one stderr line naming
// the file. The sample datasets are in the repository: missing ones fail.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "dataset/dataset.hpp"
#include "service/eval/scorer.hpp"
#include "tests/support/run_command.hpp"
#include "tests/support/temp_dir.hpp"

namespace fs = std::filesystem;
using nlohmann::json;
using namespace seamtrack::eval;

namespace {

const fs::path kDatasets = fs::path(SEAMTRACK_SOURCE_DIR) / "tests" / "data" / "datasets";
const std::string kTool = std::string(SEAMTRACK_BIN_DIR) + "/seamtrack";
const char* kPython = "/usr/bin/python3";
const char* kSamples[] = {"d1_straight_rust", "d2_curve_glare", "d3_flame", "d4_lowlight_blur", "d5_fast_curve"};

using seamtrack::test::shell_quote;

// This file's folders: seamtrack_evalcli_PID_N.
struct TempDir : seamtrack::test::TempDir {
    TempDir() : seamtrack::test::TempDir("seamtrack_evalcli") {}
};

using seamtrack::test::slurp;

void spit(const fs::path& p, const std::string& s) { std::ofstream(p, std::ios::binary | std::ios::trunc) << s; }

using Proc = seamtrack::test::CommandResult;

Proc run(const std::string& cmd) {
    TempDir io;
    return seamtrack::test::run_command(cmd, io.path);
}

json last_json_line(const std::string& out) {
    std::istringstream in(out);
    std::string line, last;
    while (std::getline(in, line))
        if (!line.empty()) last = line;
    // score.py prints Infinity / NaN (not JSON): turn them into strings first.
    for (const auto& [from, to] : {std::pair<std::string, std::string>{"-Infinity", "\"-inf\""},
                                   {"Infinity", "\"inf\""},
                                   {"NaN", "\"nan\""}}) {
        for (std::size_t p = 0; (p = last.find(from, p)) != std::string::npos; p += to.size()) {
            if (from == "Infinity" && p > 0 && last[p - 1] == '-') continue;  // already replaced
            last.replace(p, from.size(), to);
        }
    }
    return json::parse(last, nullptr, false);
}

// Every key score.py prints must appear in ours with the same value:
// finite numbers within 1e-9, Infinity/NaN (strings after last_json_line) as null.
void expect_agree(const json& py, const json& ours, const std::string& what) {
    ASSERT_TRUE(py.is_object()) << what << ": score.py output not parsed";
    ASSERT_TRUE(ours.is_object()) << what << ": seamtrack output not parsed";
    EXPECT_GE(py.size(), 12u) << what;
    for (const auto& [key, pv] : py.items()) {
        ASSERT_TRUE(ours.contains(key)) << what << ": missing key " << key;
        const json& ov = ours.at(key);
        if (pv.is_string()) {
            EXPECT_TRUE(ov.is_null()) << what << ": " << key << " score.py=" << pv << " ours=" << ov;
        } else {
            ASSERT_TRUE(ov.is_number()) << what << ": " << key << " score.py=" << pv << " ours=" << ov;
            EXPECT_NEAR(ov.get<double>(), pv.get<double>(), 1e-9) << what << ": " << key;
        }
    }
}

json score_py(const fs::path& dataset, const fs::path& pred, const std::string& extra = "") {
    const Proc p = run(std::string(kPython) + " " + shell_quote((kDatasets / "score.py").string()) + " " +
                       shell_quote(dataset.string()) + " " + shell_quote(pred.string()) + extra);
    EXPECT_EQ(p.status, 0) << p.err;
    return last_json_line(p.out);
}

// The data is part of the repository and python3 is installed by scripts/setup.sh:
// without them a test fails (a skipped test would read as passed).
void require_score_py() {
    ASSERT_TRUE(fs::exists(kDatasets / "score.py")) << "reference scorer missing: " << kDatasets / "score.py";
    ASSERT_TRUE(fs::exists(kPython)) << kPython << " missing (Debian python3, installed by scripts/setup.sh)";
}

void require_samples() {
    for (const char* name : kSamples)
        ASSERT_TRUE(fs::exists(kDatasets / name / "meta.json")) << "sample dataset missing: " << kDatasets / name;
    require_score_py();
}

#define REQUIRE_SAMPLES() ASSERT_NO_FATAL_FAILURE(require_samples())
#define REQUIRE_SCORE_PY() ASSERT_NO_FATAL_FAILURE(require_score_py())

int line_count(const std::string& s) {
    int n = 0;
    for (char c : s) n += c == '\n';
    return n;
}

// A small valid copy of d1 (first 5 frames) that the bad-input tests then break.
struct SmallCopy {
    TempDir tmp;
    fs::path dir;
    explicit SmallCopy(int frames = 5) {
        const fs::path src = kDatasets / kSamples[0];
        dir = tmp.path / "ds";
        fs::create_directories(dir / "frames");
        json meta = json::parse(slurp(src / "meta.json"));
        meta["frames"] = frames;
        spit(dir / "meta.json", meta.dump(1));
        std::istringstream truth(slurp(src / "truth.csv"));
        std::string line, out;
        for (int i = 0; std::getline(truth, line) && i <= 2 * frames; ++i) out += line + "\n";
        spit(dir / "truth.csv", out);
        for (int n = 0; n < frames; ++n) fs::copy_file(frame_path(src, n), frame_path(dir, n));
    }
};

void expect_bad_input(const std::string& args, const std::string& needle) {
    const Proc p = run(shell_quote(kTool) + " eval " + args + " --no-predictions");
    EXPECT_EQ(p.status, 2) << args << "\nstdout: " << p.out << "\nstderr: " << p.err;
    EXPECT_EQ(line_count(p.err), 1) << "stderr must be one line: " << p.err;
    EXPECT_NE(p.err.find(needle), std::string::npos) << "stderr should name " << needle << ": " << p.err;
    EXPECT_TRUE(p.out.empty()) << p.out;
}

}  // namespace

TEST(EvalCli, AgreesWithScorePyOnSamples) {
    REQUIRE_SAMPLES();
    TempDir tmp;
    for (const char* name : kSamples) {
        const fs::path ds = kDatasets / name;
        const fs::path pred = tmp.path / (std::string(name) + ".csv");
        const Proc p = run(shell_quote(kTool) + " eval " + shell_quote(ds.string()) + " --predictions " + shell_quote(pred.string()));
        ASSERT_EQ(p.status, 0) << p.err;
        EXPECT_TRUE(p.err.empty()) << "no progress/notes when stderr is not a terminal: " << p.err;
        const json ours = last_json_line(p.out);
        ASSERT_TRUE(ours.is_object()) << p.out;
        for (const char* k : {"frames", "acc_both", "acc_groove", "acc_calibration", "asserted", "confident_wrong",
                              "groove_err_px_p95", "groove_err_mm_p95", "engine_ms_p50", "engine_ms_p99",
                              "engine_fps", "mode", "threads", "dataset"})
            EXPECT_TRUE(ours.contains(k)) << name << ": key " << k;
        EXPECT_EQ(ours.value("mode", ""), "detect");
        EXPECT_EQ(ours.value("dataset", ""), name);
        EXPECT_EQ(ours.value("frames", 0), 60);
        expect_agree(score_py(ds, pred), ours, name);
        // The prediction file holds one row per frame and line.
        const SeamTable t = read_table(pred);
        EXPECT_TRUE(t.has_confidence);
        EXPECT_EQ(t.entries.size(), 120u);
    }
}

TEST(EvalCli, ScorerAgreesWithScorePyOnMixedPredictions) {
    REQUIRE_SAMPLES();
    TempDir tmp;
    for (const char* name : kSamples) {
        const fs::path ds = kDatasets / name;
        const DatasetMeta meta = load_meta(ds);
        const SeamTable truth = load_truth(ds, meta);
        // Deliberately mixed rows: exact, small/large offsets, partial coverage on
        // both sides of the 80% rule, missing lines, NaN spellings, confidences
        // around the 0.5 threshold, extra frames and out-of-image values.
        std::string csv = "frame,line,confidence";
        for (const auto& c : truth.columns) csv += "," + c;
        csv += "\n";
        for (const auto& [key, e] : truth.entries) {
            const auto [frame, line] = key;
            const int v = static_cast<int>((frame * 7 + line * 3) % 11);
            if (v == 6 && line == 1) continue;  // groove missing: not detected
            const double conf[] = {0.9, 0.7, 0.8, 0.3, 0.6, 0.9, 1.0, 0.0, 0.95, 0.5, 0.49};
            csv += std::to_string(frame) + "," + std::string(kLineNames[line]) + ",";
            csv += v == 7 ? "" : format_number(conf[v]);
            const std::size_t n = e.x.size();
            for (std::size_t i = 0; i < n; ++i) {
                const double t = e.x[i];
                std::string cell;
                switch (v) {
                    case 0: cell = format_number(t); break;
                    case 1: cell = format_number(t + 1.5); break;
                    case 2: cell = format_number(t + 2.5); break;
                    case 3: cell = format_number(t + ((i % 2) ? 3.0 : -3.0)); break;
                    case 4: cell = i < n * 85 / 100 ? format_number(t + 0.4) : ""; break;
                    case 5: cell = i < n * 75 / 100 ? format_number(t) : (i % 2 ? "nan" : "NaN"); break;
                    case 6: cell = format_number(t - 1.0); break;
                    case 7: cell = i % 3 == 0 ? "nan" : ""; break;
                    case 8: cell = format_number(t + (line ? -200.0 : 200.0)); break;
                    case 9: cell = format_number(t + 1.9 * std::sin(0.37 * static_cast<double>(i + frame))); break;
                    default: cell = i == 0 ? "-5" : format_number(t + 0.25); break;
                }
                csv += "," + cell;
            }
            csv += "\n";
        }
        csv += "999,groove,1";  // a frame score.py ignores (not in truth)
        for (std::size_t i = 0; i < truth.columns.size(); ++i) csv += ",1";
        csv += "\n";
        const fs::path pred = tmp.path / (std::string(name) + "_mixed.csv");
        spit(pred, csv);

        // C++ scorer via the CLI and in process, plain and with --tol/--conf.
        for (const std::string extra : {"", " --tol 1.0 --conf 0.8"}) {
            const Proc p = run(shell_quote(kTool) + " score " + shell_quote(ds.string()) + " " + shell_quote(pred.string()) + extra);
            ASSERT_EQ(p.status, 0) << p.err;
            const json ours = last_json_line(p.out);
            const json py = score_py(ds, pred, extra);
            expect_agree(py, ours, std::string(name) + " mixed" + extra);
            if (!extra.empty()) continue;
            // Non-trivial: some right, some wrong, some confidently wrong.
            EXPECT_GT(py.value("acc_both", 0.0), 0.05);
            EXPECT_LT(py.value("acc_both", 1.0), 0.95);
            EXPECT_GT(py.value("confident_wrong", 0.0), 0.0);
            EXPECT_LT(py.value("asserted", 1.0), 1.0);
        }
        const Score s = score(truth, read_table(pred), meta.width, meta.mm_per_px_at_ref);
        expect_agree(score_py(ds, pred), to_json(s), std::string(name) + " mixed in-process");
    }
}

TEST(EvalCli, FramesLimitScoresOnlyEvaluatedFrames) {
    REQUIRE_SAMPLES();
    TempDir tmp;
    const fs::path pred = tmp.path / "p.csv";
    const Proc p = run(shell_quote(kTool) + " eval " + shell_quote((kDatasets / kSamples[1]).string()) + " --frames 4 --threads 1 --predictions " +
                       shell_quote(pred.string()));
    ASSERT_EQ(p.status, 0) << p.err;
    const json j = last_json_line(p.out);
    EXPECT_EQ(j.value("frames", 0), 4);
    EXPECT_EQ(j.value("frames_limited", false), true);
    EXPECT_EQ(j.value("threads", 0), 1);
    EXPECT_EQ(read_table(pred).entries.size(), 8u);
}

TEST(EvalCli, TrackModeRunsTheTrackerAndReportsModes) {
    REQUIRE_SAMPLES();
    const Proc p = run(shell_quote(kTool) + " eval " + shell_quote((kDatasets / kSamples[0]).string()) +
                       " --mode track --frames 10 --no-predictions");
    ASSERT_EQ(p.status, 0) << p.err;
    const json j = last_json_line(p.out);
    EXPECT_EQ(j.value("mode", ""), "track");
    EXPECT_FALSE(j.contains("mode_note"));
    for (const char* k : {"share_detecting", "share_tracking", "share_lost", "redetections"}) EXPECT_TRUE(j.contains(k)) << k;
    EXPECT_NEAR(j.value("share_detecting", 0.0) + j.value("share_tracking", 0.0) + j.value("share_lost", 0.0), 1.0, 1e-9);
    EXPECT_GT(j.value("share_tracking", 0.0), 0.5);  // locks on the first frames of an easy sample
}

TEST(EvalCli, SmallCopyEvaluates) {
    REQUIRE_SAMPLES();
    SmallCopy c;
    const fs::path pred = c.tmp.path / "p.csv";
    const Proc p = run(shell_quote(kTool) + " eval " + shell_quote(c.dir.string()) + " --predictions " + shell_quote(pred.string()));
    ASSERT_EQ(p.status, 0) << p.err;
    expect_agree(score_py(c.dir, pred), last_json_line(p.out), "small copy");
}

TEST(EvalCli, MissingFolder) { expect_bad_input("/nonexistent/seamtrack_dataset", "/nonexistent/seamtrack_dataset"); }

TEST(EvalCli, MalformedMetaJson) {
    REQUIRE_SAMPLES();
    SmallCopy c;
    const std::string m = slurp(c.dir / "meta.json");
    spit(c.dir / "meta.json", m.substr(0, m.size() / 2));
    expect_bad_input(shell_quote(c.dir.string()), "meta.json");
    spit(c.dir / "meta.json", "\x01\x02garbage");
    expect_bad_input(shell_quote(c.dir.string()), "meta.json");
}

TEST(EvalCli, MetaMissingOrWrongKey) {
    REQUIRE_SAMPLES();
    SmallCopy c;
    json m = json::parse(slurp(c.dir / "meta.json"));
    m.erase("ref_row");
    spit(c.dir / "meta.json", m.dump());
    expect_bad_input(shell_quote(c.dir.string()), "ref_row");
    m["ref_row"] = "bottom";
    spit(c.dir / "meta.json", m.dump());
    expect_bad_input(shell_quote(c.dir.string()), "ref_row");
}

TEST(EvalCli, TruncatedTruthCsv) {
    REQUIRE_SAMPLES();
    SmallCopy c;
    const std::string t = slurp(c.dir / "truth.csv");
    spit(c.dir / "truth.csv", t.substr(0, t.size() - 300));  // cut mid-row
    expect_bad_input(shell_quote(c.dir.string()), "truth.csv");
    spit(c.dir / "truth.csv", t.substr(0, t.rfind('\n', t.size() - 2) + 1));  // last row dropped
    expect_bad_input(shell_quote(c.dir.string()), "truth.csv");
}

TEST(EvalCli, GarbageTruthCsv) {
    REQUIRE_SAMPLES();
    SmallCopy c;
    spit(c.dir / "truth.csv", "this is,not\na,truth,file\n\"");
    expect_bad_input(shell_quote(c.dir.string()), "truth.csv");
    fs::remove(c.dir / "truth.csv");
    expect_bad_input(shell_quote(c.dir.string()), "truth.csv");
}

TEST(EvalCli, CorruptPng) {
    REQUIRE_SAMPLES();
    SmallCopy c;
    const fs::path f = frame_path(c.dir, 2);
    const std::string png = slurp(f);
    spit(f, png.substr(0, png.size() / 3));  // truncated
    expect_bad_input(shell_quote(c.dir.string()), "000002.png");
    std::string flipped = png;
    flipped[flipped.size() / 2] = static_cast<char>(flipped[flipped.size() / 2] ^ 0x5A);  // damaged data
    spit(f, flipped);
    expect_bad_input(shell_quote(c.dir.string()), "000002.png");
    spit(f, "not a png at all");
    expect_bad_input(shell_quote(c.dir.string()), "000002.png");
}

TEST(EvalCli, WrongSizeOrTypePng) {
    REQUIRE_SAMPLES();
    SmallCopy c;
    const fs::path f = frame_path(c.dir, 1);
    ASSERT_TRUE(cv::imwrite(f.string(), cv::Mat(240, 320, CV_8UC1, cv::Scalar(100))));
    expect_bad_input(shell_quote(c.dir.string()), "000001.png");
    ASSERT_TRUE(cv::imwrite(f.string(), cv::Mat(480, 640, CV_8UC3, cv::Scalar(100, 100, 100))));
    expect_bad_input(shell_quote(c.dir.string()), "000001.png");
    ASSERT_TRUE(cv::imwrite(f.string(), cv::Mat(480, 640, CV_16UC1, cv::Scalar(1000))));
    expect_bad_input(shell_quote(c.dir.string()), "000001.png");
}

TEST(EvalCli, MissingOrExtraFrame) {
    REQUIRE_SAMPLES();
    SmallCopy c;
    fs::rename(frame_path(c.dir, 4), frame_path(c.dir, 5));
    expect_bad_input(shell_quote(c.dir.string()), "000004.png");
    fs::rename(frame_path(c.dir, 5), frame_path(c.dir, 4));
    fs::copy_file(frame_path(c.dir, 0), frame_path(c.dir, 7));
    expect_bad_input(shell_quote(c.dir.string()), "frames");
}

TEST(EvalCli, BadArgumentsExit2) {
    for (const std::string args : {"", "--bogus", "x --mode foo", "x --threads -1", "x --frames 0"}) {
        const Proc p = run(shell_quote(kTool) + " eval " + args);
        EXPECT_EQ(p.status, 2) << args << ": " << p.err;
    }
    EXPECT_EQ(run(shell_quote(kTool)).status, 2);  // no subcommand
    EXPECT_EQ(run(shell_quote(kTool) + " eval --help").status, 0);
}

TEST(EvalCli, UnwritablePredictionsExit1) {
    REQUIRE_SAMPLES();
    const Proc p = run(shell_quote(kTool) + " eval " + shell_quote((kDatasets / kSamples[0]).string()) +
                       " --frames 1 --predictions /nonexistent/dir/p.csv");
    EXPECT_EQ(p.status, 1) << p.err;
    EXPECT_EQ(line_count(p.err), 1) << p.err;
    EXPECT_NE(p.err.find("/nonexistent/dir/p.csv"), std::string::npos) << p.err;
}

TEST(EvalCli, SynthThenEvalAgrees) {
    REQUIRE_SCORE_PY();
    TempDir tmp;
    const fs::path ds = tmp.path / "synth_small";
    Proc p = run(shell_quote(kTool) + " synth " + shell_quote(ds.string()) +
                 " --frames 4 --seed 3 --width 320 --height 240 --pitch 8 --curvature 2 --groove bevel --flame 0.3");
    ASSERT_EQ(p.status, 0) << p.err;
    const DatasetMeta meta = load_meta(ds);
    EXPECT_EQ(meta.frames, 4);
    EXPECT_EQ(meta.width, 320);
    EXPECT_EQ(meta.ref_row, 239);
    EXPECT_EQ(meta.rows.size(), 60u);
    EXPECT_NEAR(meta.mm_per_px_at_ref, meta.camera.mm_per_px(239), 1e-12);
    const fs::path pred = tmp.path / "p.csv";
    p = run(shell_quote(kTool) + " eval " + shell_quote(ds.string()) + " --predictions " + shell_quote(pred.string()));
    ASSERT_EQ(p.status, 0) << p.err;
    expect_agree(score_py(ds, pred), last_json_line(p.out), "synth");
    // Refuses to write into a non-empty folder unless --force.
    p = run(shell_quote(kTool) + " synth " + shell_quote(ds.string()) + " --frames 2");
    EXPECT_EQ(p.status, 2) << p.err;
    p = run(shell_quote(kTool) + " synth " + shell_quote(ds.string()) + " --frames 2 --width 320 --height 240 --force");
    EXPECT_EQ(p.status, 0) << p.err;
    EXPECT_EQ(load_meta(ds).frames, 2);
    check_frame_files(ds, load_meta(ds));
}
