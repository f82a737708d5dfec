// seamtrackd playing a sample dataset folder (camera.source file:DIR): the
// dataset's meta.json sets the geometry, and every valid register image a mock
// PLC reads matches that frame's truth at the torch row.
#include <gtest/gtest.h>

#include <cmath>

#include "daemon_test_support.hpp"
#include "dataset/dataset.hpp"

using namespace seamtrack;
using namespace seamtrack::test;
namespace reg = protocol::reg;
namespace sb = protocol::status_bit;

TEST(SeamtrackdFileSource, DatasetFolderOffsetsMatchTheTruth) {
    const std::string ds = source_dir() + "/tests/data/datasets/d1_straight_rust";
    ASSERT_TRUE(fs::exists(ds + "/meta.json")) << "sample dataset missing: " << ds;
    const eval::DatasetMeta meta = eval::load_meta(ds);
    const eval::SeamTable truth = eval::load_truth(ds, meta);
    // Truth at the torch row: linear through the two truth rows nearest to it (the
    // truth rows are every 4th row; the torch row may lie beyond the last one).
    ASSERT_GE(meta.rows.size(), 2u);
    std::size_t c0 = 0;
    for (std::size_t i = 0; i + 1 < meta.rows.size(); ++i)
        if (std::abs(meta.rows[i] - meta.ref_row) < std::abs(meta.rows[c0] - meta.ref_row)) c0 = i;
    const std::size_t c1 = c0 + 1;
    const auto truth_at_torch = [&](const std::vector<double>& x) {
        const double y0 = meta.rows[c0], y1 = meta.rows[c1];
        return x[c0] + (x[c1] - x[c0]) * (meta.ref_row - y0) / (y1 - y0);
    };

    // No geometry in the file: it must come from meta.json (640x480 here, not the 768x576 default).
    std::string yaml = "camera: {source: \"file:";
    yaml += ds;
    yaml += "\", frame_rate_hz: 20, loop: true}\n";
    Daemon d("filesrc", yaml);
    ASSERT_TRUE(d.wait_http(20s)) << d.proc.log();
    MockPlc plc(d.modbus_port);
    ASSERT_TRUE(wait_for([&] { return plc.connect(); }, 5s));
    int checked = 0;
    std::uint32_t last_frame = UINT32_MAX;
    const auto end = std::chrono::steady_clock::now() + 15s;
    while (checked < 20 && std::chrono::steady_clock::now() < end) {
        std::this_thread::sleep_for(30ms);
        auto r = plc.read_all();
        ASSERT_TRUE(r);
        if (!bit(*r, sb::valid)) continue;
        const std::uint32_t frame = u32(*r, reg::frame_id);
        if (frame == last_frame) continue;
        last_frame = frame;
        const auto n = static_cast<std::int64_t>(frame % static_cast<std::uint32_t>(meta.frames));
        const auto t = truth.entries.find({n, 1});  // 1 = groove
        ASSERT_NE(t, truth.entries.end());
        double X = NAN, Z = NAN;
        ASSERT_TRUE(meta.camera.image_to_plate(truth_at_torch(t->second.x), meta.ref_row, X, Z));
        EXPECT_NEAR(i32(*r, reg::groove_offset_um), X * 1000.0, 100.0) << "frame " << n;
        ++checked;
    }
    EXPECT_GE(checked, 20) << d.proc.log();
    EXPECT_NE(d.proc.log().find("from meta.json"), std::string::npos);
    const auto st = d.proc.stop(SIGTERM, 10s);
    ASSERT_TRUE(st);
    EXPECT_EQ(WEXITSTATUS(*st), 0) << d.proc.log();
}
