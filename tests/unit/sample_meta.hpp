// The dataset tests' one meta.json: valid, 2 frames of 640 x 480, rows 0, 4, 8, with
// keys the reader does not know (ignored) at the top level and in "camera".
#pragma once

#include <string>

namespace seamtrack::test {

inline const std::string kSampleMeta = R"({
 "format": "seam-dataset/1", "name": "t1", "width": 640, "height": 480, "fps": 25, "frames": 2,
 "rows": [0, 4, 8], "lines": ["calibration", "groove"],
 "camera": {"focal_px": 1700, "cx": 319.5, "cy": 239.5, "height_mm": 260, "pitch_deg": 0, "extra": 1},
 "travel_mm_per_frame": 1.5, "line_spacing_mm": 35, "ref_row": 479, "mm_per_px_at_ref": 0.15,
 "description": "unknown keys are ignored", "future_key": {"a": [1, 2]}
})";

// The same with `extra` (`, "key": value`, ...) at the end of the top-level object.
inline std::string sample_meta_with(const std::string& extra) {
    std::string s = kSampleMeta;
    s.insert(s.rfind('}'), extra);
    return s;
}

}  // namespace seamtrack::test
