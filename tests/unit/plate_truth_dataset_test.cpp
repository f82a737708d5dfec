// plate_truth.csv: written by `seamtrack synth` (write_synth_dataset) at ref_row from
// the generator's exact path, read back by load_plate_truth (optional file; malformed
// = DatasetError naming the file).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <map>
#include <string>

#include "dataset/dataset.hpp"
#include "service/eval/plate_score.hpp"
#include "service/eval/synth.hpp"
#include "sim/plate_truth.hpp"
#include "tests/support/temp_dir.hpp"
#include "tests/unit/expect_dataset_error.hpp"
#include "tests/unit/sample_meta.hpp"

namespace fs = std::filesystem;
using namespace seamtrack;
using namespace seamtrack::eval;
using seamtrack::test::expect_dataset_error;
using seamtrack::test::sample_meta_with;

namespace {

// This file's folders: seamtrack_plate_truth_test_PID_N.
struct TempDir : seamtrack::test::TempDir {
    TempDir() : seamtrack::test::TempDir("seamtrack_plate_truth_test") {}
};

const char* kHeader = "frame,calibration_mm,groove_mm,spacing_mm,heading_deg,curvature_per_m\n";

}  // namespace

TEST(PlateTruthDataset, AbsentFileMeansNoPlateTruth) {
    TempDir d;
    d.write("meta.json", sample_meta_with(""));
    const DatasetMeta m = load_meta(d.path);
    EXPECT_TRUE(m.plate_truth.empty());
    EXPECT_FALSE(load_plate_truth(d.path, m).has_value());
}

TEST(PlateTruthDataset, RoundTripIsExactAndDefaultNameIsFound) {
    TempDir d;
    d.write("meta.json", sample_meta_with(""));
    PlateTruthTable t;
    t.frames[0] = PlateTruthRow{{-17.125, 17.875}, 35.0, 4.0000000001, -3.3333333333333335};
    t.frames[1] = PlateTruthRow{{-16.9, std::nan("")}, std::nan(""), -0.1, 0.0};
    write_plate_truth(d.path / kPlateTruthFile, t);
    const auto r = load_plate_truth(d.path, load_meta(d.path));  // no meta key: default name
    ASSERT_TRUE(r.has_value());
    EXPECT_EQ(r->row, 479);
    ASSERT_EQ(r->frames.size(), 2u);
    EXPECT_EQ(r->frames.at(0).offset_mm[1], 17.875);
    EXPECT_EQ(r->frames.at(0).heading_deg, 4.0000000001);
    EXPECT_EQ(r->frames.at(0).curvature_per_m, -3.3333333333333335);
    EXPECT_TRUE(std::isnan(r->frames.at(1).offset_mm[1]));
    EXPECT_TRUE(std::isnan(r->frames.at(1).spacing_mm));
    EXPECT_EQ(r->frames.at(1).heading_deg, -0.1);
}

TEST(PlateTruthDataset, MetaKeyNamesTheFile) {
    TempDir d;
    d.write("meta.json", sample_meta_with(R"(, "plate_truth": "pt.csv")"));
    const DatasetMeta m = load_meta(d.path);
    EXPECT_EQ(m.plate_truth, "pt.csv");
    // Named but missing: the meta promised it.
    expect_dataset_error([&] { load_plate_truth(d.path, m); }, {"pt.csv", "missing"});
    // Columns in another order, one extra column: fine.
    d.write("pt.csv", "heading_deg,frame,x,calibration_mm,groove_mm,spacing_mm,curvature_per_m\n"
                      "1.5,0,9,-17,18,35,2\n2.5,1,9,-16,19,35,2\n");
    const auto r = load_plate_truth(d.path, m);
    ASSERT_TRUE(r.has_value());
    EXPECT_EQ(r->frames.at(1).heading_deg, 2.5);
    EXPECT_EQ(r->frames.at(1).offset_mm[0], -16);
    for (const char* bad : {R"(, "plate_truth": 3)", R"(, "plate_truth": "../x.csv")", R"(, "plate_truth": "")",
                            R"(, "plate_truth": "/etc/passwd")"}) {
        d.write("meta.json", sample_meta_with(bad));
        expect_dataset_error([&] { load_meta(d.path); }, {"meta.json", "plate_truth"});
    }
}

TEST(PlateTruthDataset, MalformedFileNamesFileAndProblem) {
    TempDir d;
    d.write("meta.json", sample_meta_with(""));
    const DatasetMeta m = load_meta(d.path);
    const std::string ok0 = "0,-17,18,35,1,2\n", ok1 = "1,-17,18,35,1,2\n";
    const std::pair<std::string, std::string> cases[] = {
        {"", "empty"},
        {"frame,calibration_mm,groove_mm,spacing_mm,heading_deg\n" + ok0 + ok1, "curvature_per_m"},
        {std::string(kHeader) + ok0, "frame 1"},                       // truncated
        {std::string(kHeader) + ok0 + ok1 + "2,-17,18,35,1,2\n", "frame 2"},
        {std::string(kHeader) + ok0 + ok0 + ok1, "repeated"},
        {std::string(kHeader) + ok0 + "1,-17,18,35,1\n", "fields"},
        {std::string(kHeader) + ok0 + "1,-17,abc,35,1,2\n", "groove_mm"},
        {std::string(kHeader) + "x,-17,18,35,1,2\n" + ok1, "not an integer"},
    };
    for (const auto& [text, needle] : cases) {
        SCOPED_TRACE(text);
        d.write(kPlateTruthFile, text);
        expect_dataset_error([&] { load_plate_truth(d.path, m); }, {"plate_truth.csv", needle});
    }
}

// seamtrack synth writes the generator's truth at ref_row and names it in meta.json.
TEST(PlateTruthDataset, SynthWritesTruthAtTheRefRow) {
    TempDir d;
    SynthOptions o;
    o.spec.camera.width = 160;
    o.spec.camera.height = 128;
    o.spec.camera.cx = 79.5;
    o.spec.camera.cy = 63.5;
    o.spec.camera.focal_px = 425;
    o.spec.camera.pitch_deg = 10;
    o.spec.heading_deg = 5;
    o.spec.curvature_per_m = 3.5;
    o.frames = 3;
    o.force = true;
    write_synth_dataset(d.path, o);
    const DatasetMeta m = load_meta(d.path);
    EXPECT_EQ(m.plate_truth, "plate_truth.csv");
    const auto r = load_plate_truth(d.path, m);
    ASSERT_TRUE(r.has_value());
    ASSERT_EQ(r->frames.size(), 3u);
    const vision::SceneGenerator gen(o.spec, o.seed);
    for (int n = 0; n < 3; ++n) {
        const vision::PlateTruth t = vision::plate_truth_at_row(o.spec, gen.render(n), m.ref_row);
        const PlateTruthRow& row = r->frames.at(n);
        EXPECT_EQ(row.offset_mm[0], t.offset_mm[0]);
        EXPECT_EQ(row.offset_mm[1], t.offset_mm[1]);
        EXPECT_EQ(row.spacing_mm, t.spacing_mm);
        EXPECT_EQ(row.heading_deg, t.heading_deg);
        EXPECT_EQ(row.curvature_per_m, t.curvature_per_m);
    }
    // The path turns: heading at the torch row grows frame by frame (curvature > 0).
    EXPECT_GT(r->frames.at(2).heading_deg, r->frames.at(0).heading_deg);
}

TEST(PlateScore, PercentilesOverFramesInBothTables) {
    PlateTruthTable t;
    for (int n = 0; n < 4; ++n) t.frames[n] = PlateTruthRow{{-17, 18}, 35, 2.0, 3.5};
    std::map<std::int64_t, PlateTruthRow> m;
    m[0] = PlateTruthRow{{-17.01, 18.02}, 35, 2.1, 3.4};
    m[1] = PlateTruthRow{{-17, 18.04}, 35, 1.7, 3.5};
    m[2] = PlateTruthRow{{-17, std::nan("")}, 35, 2.0, 3.5};  // not scored: no measurement
    m[9] = PlateTruthRow{{-17, 18}, 35, 2.0, 3.5};            // not scored: no truth
    const PlateScore s = score_plate(t, m);
    EXPECT_EQ(s.frames, 2);
    EXPECT_NEAR(s.heading_err_deg_p50, 0.3, 1e-12);  // sorted {0.1, 0.3}[int(0.5 * 2)]
    EXPECT_NEAR(s.heading_err_deg_max, 0.3, 1e-12);
    EXPECT_NEAR(s.curvature_err_per_m_p50, 0.1, 1e-12);
    EXPECT_NEAR(s.groove_err_mm_p95, 0.04, 1e-12);
    EXPECT_NEAR(s.calibration_err_mm_p50, 0.01, 1e-12);
    const auto j = to_json(s);
    EXPECT_EQ(j["frames"], 2);
    EXPECT_TRUE(to_json(score_plate(t, {}))["heading_err_deg_p50"].is_null());
}
