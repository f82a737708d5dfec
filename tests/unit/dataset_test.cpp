// Dataset reader/writer: meta parsing, CSV round trip, and malformed input
// always ending in a DatasetError that names the file (never a crash).
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <random>
#include <string>

#include <nlohmann/json.hpp>

#include "dataset/dataset.hpp"
#include "tests/support/temp_dir.hpp"
#include "tests/unit/expect_dataset_error.hpp"
#include "tests/unit/sample_meta.hpp"

namespace fs = std::filesystem;
using namespace seamtrack::eval;
using seamtrack::test::expect_dataset_error;

namespace {

using seamtrack::test::kSampleMeta;

std::string replace_once(std::string s, const std::string& from, const std::string& to) {
    const auto p = s.find(from);
    EXPECT_NE(p, std::string::npos) << from;
    if (p != std::string::npos) s.replace(p, from.size(), to);
    return s;
}

// The sample meta.json with `from` replaced by `to`: refused, naming the file and `needle`.
struct MetaEdit {
    const char* from;
    const char* to;
    const char* needle;
};
void expect_meta_refused(const MetaEdit& e, const std::string& file = "m.json") {
    SCOPED_TRACE(std::string(e.from) + " -> " + e.to);
    expect_dataset_error([&] { parse_meta(replace_once(kSampleMeta, e.from, e.to), file); }, {file, e.needle});
}

// This file's folders: seamtrack_dataset_test_PID_N.
struct TempDir : seamtrack::test::TempDir {
    TempDir() : seamtrack::test::TempDir("seamtrack_dataset_test") {}
};

fs::path samples() { return fs::path(SEAMTRACK_SOURCE_DIR) / "tests" / "data" / "datasets"; }

bool same(double a, double b) { return (std::isnan(a) && std::isnan(b)) || std::memcmp(&a, &b, sizeof a) == 0; }

}  // namespace

TEST(DatasetMeta, ParsesAllKeysAndIgnoresUnknown) {
    const DatasetMeta m = parse_meta(kSampleMeta, "meta.json");
    EXPECT_EQ(m.name, "t1");
    EXPECT_EQ(m.width, 640);
    EXPECT_EQ(m.height, 480);
    EXPECT_EQ(m.frames, 2);
    EXPECT_DOUBLE_EQ(m.fps, 25);
    EXPECT_EQ(m.rows, (std::vector<int>{0, 4, 8}));
    EXPECT_DOUBLE_EQ(m.camera.focal_px, 1700);
    EXPECT_DOUBLE_EQ(m.camera.cx, 319.5);
    EXPECT_DOUBLE_EQ(m.camera.cy, 239.5);
    EXPECT_DOUBLE_EQ(m.camera.height_mm, 260);
    EXPECT_DOUBLE_EQ(m.camera.pitch_deg, 0);
    EXPECT_EQ(m.camera.width, 640);
    EXPECT_EQ(m.camera.height, 480);
    EXPECT_DOUBLE_EQ(m.travel_mm_per_frame, 1.5);
    EXPECT_DOUBLE_EQ(m.line_spacing_mm, 35);
    EXPECT_EQ(m.ref_row, 479);
    EXPECT_DOUBLE_EQ(m.mm_per_px_at_ref, 0.15);
}

// meta_json is what synth and a recording write: parse_meta reads every field back
// bit for bit, and the optional keys are left out when unset.
TEST(DatasetMeta, WrittenMetaReadsBackExactly) {
    DatasetMeta m = parse_meta(kSampleMeta, "meta.json");
    m.camera.focal_px = 1700.0 / 3;  // no short decimal form
    m.mm_per_px_at_ref = 0.1 + 0.2;
    m.plate_truth = "plate_truth.csv";
    const nlohmann::json j = meta_json(m);
    const DatasetMeta back = parse_meta(j.dump(1), "written.json");
    EXPECT_EQ(back.name, m.name);
    EXPECT_EQ(back.width, m.width);
    EXPECT_EQ(back.height, m.height);
    EXPECT_EQ(back.frames, m.frames);
    EXPECT_TRUE(same(back.fps, m.fps));
    EXPECT_EQ(back.rows, m.rows);
    EXPECT_TRUE(same(back.camera.focal_px, m.camera.focal_px));
    EXPECT_TRUE(same(back.camera.cx, m.camera.cx));
    EXPECT_TRUE(same(back.camera.cy, m.camera.cy));
    EXPECT_TRUE(same(back.camera.height_mm, m.camera.height_mm));
    EXPECT_TRUE(same(back.camera.pitch_deg, m.camera.pitch_deg));
    EXPECT_TRUE(same(back.travel_mm_per_frame, m.travel_mm_per_frame));
    EXPECT_TRUE(same(back.line_spacing_mm, m.line_spacing_mm));
    EXPECT_EQ(back.ref_row, m.ref_row);
    EXPECT_TRUE(same(back.mm_per_px_at_ref, m.mm_per_px_at_ref));
    EXPECT_EQ(back.plate_truth, m.plate_truth);
    EXPECT_EQ(j.at("format"), "seam-dataset/1");
    EXPECT_EQ(j.at("lines"), nlohmann::json::array({"calibration", "groove"}));

    m.fps = 0;
    m.plate_truth.clear();
    const nlohmann::json bare = meta_json(m);
    EXPECT_FALSE(bare.contains("fps"));
    EXPECT_FALSE(bare.contains("plate_truth"));
    EXPECT_EQ(parse_meta(bare.dump(), "bare.json").fps, 0);
}

TEST(DatasetMeta, MissingRequiredKeyNamesFileAndKey) {
    for (const MetaEdit& e : {MetaEdit{R"("focal_px": 1700,)", "", "camera.focal_px"},
                              MetaEdit{R"("ref_row": 479,)", "", "ref_row"},
                              MetaEdit{R"("rows": [0, 4, 8],)", "", "rows"}})
        expect_meta_refused(e, "d/meta.json");
}

TEST(DatasetMeta, WrongTypeNamesKey) {
    for (const MetaEdit& e : {MetaEdit{R"("width": 640)", R"("width": "640")", "width"},
                              MetaEdit{R"("frames": 2)", R"("frames": 2.5)", "frames"},
                              MetaEdit{R"("rows": [0, 4, 8])", R"("rows": [0, "4"])", "rows[1]"},
                              MetaEdit{R"("camera": {)", R"("camera": 3, "x": {)", "camera"}})
        expect_meta_refused(e);
}

TEST(DatasetMeta, RejectsValuesThatCannotDescribeTheDataset) {
    for (const MetaEdit& e : {MetaEdit{"[0, 4, 8]", "[0, 480]", "rows[1]"},
                              MetaEdit{"[0, 4, 8]", "[0, 4, 4]", "repeated"},
                              MetaEdit{R"("ref_row": 479)", R"("ref_row": 480)", "ref_row"},
                              MetaEdit{R"("width": 640)", R"("width": 0)", "width"},
                              MetaEdit{R"("pitch_deg": 0)", R"("pitch_deg": 80)", "camera"},
                              MetaEdit{"seam-dataset/1", "other/2", "format"}})
        expect_meta_refused(e);
}

TEST(DatasetMeta, MalformedJsonNeverCrashes) {
    const std::string cases[] = {"", "{", "[1,2]", "null", "{]", "\xff\xfe\x00", "{\"width\": 640,", "123",
                                 kSampleMeta.substr(0, 200)};
    for (const auto& c : cases) expect_dataset_error([&] { parse_meta(c, "x/meta.json"); }, {"x/meta.json"});
    // Random truncations and byte flips of a valid file: parse or DatasetError, nothing else.
    std::mt19937 rng(7);
    const std::string base = kSampleMeta;
    for (int i = 0; i < 2000; ++i) {
        std::string s = base.substr(0, rng() % (base.size() + 1));
        if (!s.empty() && (rng() & 1)) s[rng() % s.size()] = static_cast<char>(rng() & 0xFF);
        try {
            parse_meta(s, "meta.json");
        } catch (const DatasetError& e) {
            EXPECT_NE(std::string(e.what()).find("meta.json"), std::string::npos);
        }
    }
}

TEST(DatasetMeta, LoadMetaMissingDirOrFile) {
    expect_dataset_error([] { load_meta("/nonexistent/seamtrack/dir"); }, {"/nonexistent/seamtrack/dir"});
    TempDir d;
    expect_dataset_error([&] { load_meta(d.path); }, {"meta.json", "missing"});
    d.write("meta.json", replace_once(kSampleMeta, R"("name": "t1", )", ""));
    EXPECT_EQ(load_meta(d.path).name, d.path.filename().string());  // folder name when no "name"
}

TEST(DatasetCsv, RoundTripIsExact) {
    SeamTable t;
    t.columns = row_columns({0, 4, 8, 12});
    t.has_confidence = true;
    const double nan = std::numeric_limits<double>::quiet_NaN();
    t.entries[{0, 0}] = {0.25, {1.0 / 3.0, 208.942, nan, -0.5}};
    t.entries[{0, 1}] = {1.0, {437.788123456789, 1e-300, 639.999999999, 0.0}};
    t.entries[{7, 1}] = {0.0, {nan, nan, nan, nan}};
    t.entries[{12, 0}] = {0.1 + 0.2, {std::nextafter(100.0, 200.0), 5e15, 7, 123456.789}};
    const std::string text = format_table(t);
    EXPECT_EQ(text.substr(0, text.find('\n')), "frame,line,confidence,y0,y4,y8,y12");
    const SeamTable u = parse_table(text, "p.csv");
    EXPECT_EQ(u.columns, t.columns);
    EXPECT_TRUE(u.has_confidence);
    ASSERT_EQ(u.entries.size(), t.entries.size());
    for (const auto& [k, e] : t.entries) {
        const auto& f = u.entries.at(k);
        EXPECT_TRUE(same(f.confidence, e.confidence));
        ASSERT_EQ(f.x.size(), e.x.size());
        for (std::size_t i = 0; i < e.x.size(); ++i) EXPECT_TRUE(same(f.x[i], e.x[i])) << k.first << " " << i;
    }
    // Truth-style table (no confidence), fixed decimals.
    t.has_confidence = false;
    const SeamTable v = parse_table(format_table(t, 3), "t.csv");
    EXPECT_FALSE(v.has_confidence);
    EXPECT_DOUBLE_EQ(v.entries.at({0, 0}).x[1], 208.942);
}

TEST(DatasetCsv, EmptyAndNanCellsAreNoEstimate) {
    const auto t = parse_table("frame,line,confidence,y0,y4,y8,y12\r\n"
                               "3,groove,,nan,NaN,, 12.5 \r\n"
                               "\r\n"
                               "3,\"calibration\",0.75,+1,inf,1e999,\"2\"\r\n",
                               "p.csv");
    const auto& g = t.entries.at({3, 1});
    EXPECT_EQ(g.confidence, 0.0);  // empty confidence = 0, like score.py
    EXPECT_TRUE(std::isnan(g.x[0]) && std::isnan(g.x[1]) && std::isnan(g.x[2]));
    EXPECT_EQ(g.x[3], 12.5);
    const auto& c = t.entries.at({3, 0});
    EXPECT_EQ(c.confidence, 0.75);
    EXPECT_EQ(c.x[0], 1.0);
    EXPECT_TRUE(std::isinf(c.x[1]) && std::isinf(c.x[2]));  // Python float() semantics
    EXPECT_EQ(c.x[3], 2.0);
}

TEST(DatasetCsv, LaterDuplicateRowWins) {
    const auto t = parse_table("frame,line,y0\n1,groove,5\n1,groove,6\n", "t.csv");
    EXPECT_EQ(t.entries.at({1, 1}).x[0], 6.0);
}

TEST(DatasetCsv, MalformedInputNamesFile) {
    const std::string h = "frame,line,confidence,y0,y4\n";
    const std::pair<std::string, std::string> cases[] = {
        {"", "empty"},
        {"frame,y0\n1,2\n", "'frame' and 'line'"},
        {"frame,line,y0,y0\n", "repeated"},
        {h + "0,groove,0.5,1\n", "line 2"},           // truncated row
        {h + "0,groove,0.5,1,2,3\n", "line 2"},       // extra field
        {h + "x,groove,0.5,1,2\n", "frame"},
        {h + "0,torch,0.5,1,2\n", "unknown line"},
        {h + "0,groove,high,1,2\n", "confidence"},
        {h + "0,groove,0.5,1,abc\n", "y4"},
        {h + "0,groove,0.5,\"1,2\n", "unterminated"},
        {h + "0,groove,0.5,\"1\"x,2\n", "quote"},
        {"\x89PNG\r\n\x1a\n\0\0\0\rIHDR", "p.csv"},
    };
    for (const auto& [text, needle] : cases) expect_dataset_error([&] { parse_table(text, "p.csv"); }, {"p.csv", needle});
}

TEST(DatasetCsv, RandomGarbageNeverCrashes) {
    std::mt19937 rng(11);
    const std::string base = "frame,line,confidence,y0,y4\n0,calibration,0.9,1.5,2.5\n0,groove,0.8,,nan\n";
    const char alphabet[] = "0123456789,.\"\n\r-+eEnaigrovcltyf \t";
    for (int i = 0; i < 3000; ++i) {
        std::string s = base.substr(0, rng() % (base.size() + 1));
        const int edits = static_cast<int>(rng() % 4);
        for (int k = 0; k < edits && !s.empty(); ++k) s[rng() % s.size()] = alphabet[rng() % (sizeof alphabet - 1)];
        if (i % 3 == 0)
            for (int k = 0; k < 40; ++k) s.push_back(static_cast<char>(rng() & 0xFF));
        try {
            const auto t = parse_table(s, "fuzz.csv");
            for (const auto& [key, e] : t.entries) EXPECT_EQ(e.x.size(), t.columns.size());
        } catch (const DatasetError& e) {
            EXPECT_NE(std::string(e.what()).find("fuzz.csv"), std::string::npos);
        }
    }
}

TEST(DatasetFiles, FramePathIsZeroPadded) {
    EXPECT_EQ(frame_path("d", 7), fs::path("d") / "frames" / "000007.png");
    EXPECT_EQ(frame_path("d", 1234567), fs::path("d") / "frames" / "1234567.png");
}

TEST(DatasetFiles, TruthMustCoverEveryFrameAndMatchRows) {
    TempDir d;
    d.write("meta.json", kSampleMeta);
    const DatasetMeta m = load_meta(d.path);
    d.write("truth.csv", "frame,line,y0,y4,y8\n0,calibration,1,2,3\n0,groove,4,5,6\n1,calibration,1,2,3\n");
    expect_dataset_error([&] { load_truth(d.path, m); }, {"truth.csv", "frame 1"});
    d.write("truth.csv", "frame,line,y0,y4,y9\n0,calibration,1,2,3\n0,groove,4,5,6\n");
    expect_dataset_error([&] { load_truth(d.path, m); }, {"truth.csv", "rows"});
    d.write("truth.csv",
            "frame,line,y0,y4,y8\n0,calibration,1,2,3\n0,groove,4,5,6\n1,calibration,1,2,3\n1,groove,1,2,3\n"
            "2,groove,1,2,3\n");
    expect_dataset_error([&] { load_truth(d.path, m); }, {"truth.csv", "frame 2"});
    d.write("truth.csv",
            "frame,line,y0,y4,y8\n0,calibration,1,2,3\n0,groove,4,5,6\n1,calibration,1,2,3\n1,groove,1,2,3\n");
    EXPECT_EQ(load_truth(d.path, m).entries.size(), 4u);
    // frames/ missing, then a frame file missing.
    expect_dataset_error([&] { check_frame_files(d.path, m); }, {"frames"});
    d.write("frames/000000.png", "x");
    expect_dataset_error([&] { check_frame_files(d.path, m); }, {"000001.png", "missing"});
    d.write("frames/000001.png", "x");
    check_frame_files(d.path, m);
    expect_dataset_error([&] { load_frame(d.path, m, 1); }, {"000001.png", "not a PNG"});
    d.write("frames/000002.png", "x");
    expect_dataset_error([&] { check_frame_files(d.path, m); }, {"frames", "3 PNG files"});
}

TEST(DatasetFiles, LoadsEverySampleDataset) {
    for (const char* name : {"d1_straight_rust", "d2_curve_glare", "d3_flame", "d4_lowlight_blur", "d5_fast_curve"}) {
        const fs::path d = samples() / name;
        ASSERT_TRUE(fs::exists(d / "meta.json")) << "sample dataset missing: " << d;
        const DatasetMeta m = load_meta(d);
        EXPECT_EQ(m.name, name);
        EXPECT_GT(m.frames, 0) << name;
        const SeamTable t = load_truth(d, m);
        EXPECT_EQ(t.entries.size(), static_cast<std::size_t>(2 * m.frames)) << name;
        check_frame_files(d, m);
        for (const auto n : {std::uint64_t{0}, static_cast<std::uint64_t>(m.frames - 1)}) {
            const cv::Mat img = load_frame(d, m, n);
            EXPECT_EQ(img.type(), CV_8UC1) << name << " frame " << n;
            EXPECT_EQ(img.cols, m.width) << name;
            EXPECT_EQ(img.rows, m.height) << name;
        }
    }
}
