// libFuzzer target: a dataset's meta.json (seamtrack eval / score read it from
// any folder they are given).
//
// parse_meta() documents one failure mode: DatasetError, whose what() is one
// line naming the file. Anything else escaping (nlohmann::json exceptions,
// std::out_of_range, ...) is a finding. A result must satisfy what the reader
// promises its users (dataset.hpp, FORMAT.md): size 16..8192, frames >= 1,
// rows unique within [0, height), camera geometry valid and of the same size,
// positive spacing and scale, ref_row inside the image, finite numbers.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <set>
#include <string>

#include "dataset/dataset.hpp"
#include "tests/fuzz/fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    using namespace seamtrack::eval;
    const std::string text(reinterpret_cast<const char*>(data), size);
    const auto meta = fuzz_read_dataset<DatasetError>(parse_meta, text, "meta.json");
    if (!meta) return 0;
    const DatasetMeta& m = *meta;
    FUZZ_CHECK(m.width >= 16 && m.width <= 8192 && m.height >= 16 && m.height <= 8192, "frame size", text);
    FUZZ_CHECK(m.frames >= 1, "frames", text);
    FUZZ_CHECK(!m.rows.empty(), "rows", text);
    std::set<int> rows;
    for (const int r : m.rows) {
        FUZZ_CHECK(r >= 0 && r < m.height, "row outside the image", text);
        FUZZ_CHECK(rows.insert(r).second, "row repeated", text);
    }
    FUZZ_CHECK(m.camera.width == m.width && m.camera.height == m.height, "camera size", text);
    const char* why = m.camera.invalid_reason();
    FUZZ_CHECK(why == nullptr || *why == '\0', "camera geometry accepted although invalid", text, why);
    FUZZ_CHECK(std::isfinite(m.camera.focal_px) && std::isfinite(m.camera.cx) && std::isfinite(m.camera.cy) &&
                   std::isfinite(m.camera.height_mm) && std::isfinite(m.camera.pitch_deg),
               "camera numbers", text);
    FUZZ_CHECK(std::isfinite(m.fps) && m.fps >= 0, "fps", text);
    FUZZ_CHECK(std::isfinite(m.travel_mm_per_frame), "travel_mm_per_frame", text);
    FUZZ_CHECK(std::isfinite(m.line_spacing_mm) && m.line_spacing_mm > 0, "line_spacing_mm", text);
    FUZZ_CHECK(m.ref_row >= 0 && m.ref_row < m.height, "ref_row", text);
    FUZZ_CHECK(std::isfinite(m.mm_per_px_at_ref) && m.mm_per_px_at_ref > 0, "mm_per_px_at_ref", text);
    // What load_truth() and the writers build from the rows.
    FUZZ_CHECK(row_columns(m.rows).size() == m.rows.size(), "row_columns", text);
    return 0;
}
