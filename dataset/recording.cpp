#include "dataset/recording.hpp"

#include <array>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>

#include <nlohmann/json.hpp>

namespace seamtrack::eval {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr std::size_t kFixedColumns = 17;  // before the position columns

[[noreturn]] void recording_fail(const std::string& file, const std::string& what) { throw DatasetError(file + ": " + what); }

std::vector<std::string_view> split(std::string_view line) {
    std::vector<std::string_view> out;
    for (std::size_t start = 0;;) {
        const std::size_t comma = line.find(',', start);
        out.push_back(line.substr(start, comma == std::string_view::npos ? std::string_view::npos : comma - start));
        if (comma == std::string_view::npos) return out;
        start = comma + 1;
    }
}

double to_double(std::string_view s, const std::string& file, std::size_t line) {
    if (s.empty()) return std::numeric_limits<double>::quiet_NaN();
    double v = 0;
    const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
    if (ec != std::errc() || p != s.data() + s.size())
        recording_fail(file, "line " + std::to_string(line) + ": not a number '" + std::string(s) + "'");
    return v;
}

std::uint64_t to_u64(std::string_view s, const std::string& file, std::size_t line) {
    std::uint64_t v = 0;
    const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
    if (s.empty() || ec != std::errc() || p != s.data() + s.size())
        recording_fail(file, "line " + std::to_string(line) + ": not an unsigned integer '" + std::string(s) + "'");
    return v;
}

std::string hex(std::uint64_t v) {
    char buf[17];
    std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(v));
    return buf;
}
std::string hex(double d) {
    std::uint64_t v = 0;
    std::memcpy(&v, &d, sizeof v);
    return hex(v);
}
std::uint64_t unhex(const std::string& s, const std::string& file) {
    std::uint64_t v = 0;
    const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v, 16);
    if (s.size() != 16 || ec != std::errc() || p != s.data() + s.size()) recording_fail(file, "bad hex word '" + s + "'");
    return v;
}
double unhex_double(const std::string& s, const std::string& file) {
    const std::uint64_t v = unhex(s, file);
    double d = 0;
    std::memcpy(&d, &v, sizeof d);
    return d;
}

}  // namespace

const char* mode_name(vision::EngineMode m) {
    switch (m) {
        case vision::EngineMode::kDetecting: return "detecting";
        case vision::EngineMode::kTracking: return "tracking";
        case vision::EngineMode::kLost: return "lost";
    }
    return "detecting";
}

std::string results_header(const std::vector<int>& rows) {
    std::string h =
        "frame,sequence,camera_frame_id,engine_frame_id,capture_time_s,travel_mm,engine_reset,mode,"
        "calibration_offset_mm,groove_offset_mm,spacing_mm,heading_deg,curvature_per_m,"
        "confidence_calibration,confidence_groove,found,valid";
    for (int line = 0; line < 2; ++line) {
        for (int r : rows) {
            h += ',';
            h += kLineNames[static_cast<std::size_t>(line)];
            h += "_y";
            h += std::to_string(r);
        }
    }
    return h;
}

std::string format_result_row(const RecordedResult& r) {
    std::string s;
    const auto field = [&s](std::string_view v) {
        if (!s.empty()) s += ',';
        s += v;
    };
    field(std::to_string(r.frame));
    field(std::to_string(r.sequence));
    field(std::to_string(r.camera_frame_id));
    field(std::to_string(r.engine_frame_id));
    field(format_number(r.capture_time_s));
    field(format_number(r.travel_mm));
    field(r.engine_reset ? "1" : "0");
    field(r.mode);
    for (double v : {r.offset_mm[0], r.offset_mm[1], r.spacing_mm, r.heading_deg, r.curvature_per_m,
                     r.confidence[0], r.confidence[1]})
        field(format_number(v));
    field(r.found ? "1" : "0");
    field(r.valid ? "1" : "0");
    for (const auto& xs : r.x)
        for (double x : xs) {
            s += ',';
            s += format_number(x);
        }
    return s;
}

std::vector<RecordedResult> parse_results(const std::string& text, const std::string& file, std::size_t rows) {
    std::vector<RecordedResult> out;
    std::size_t line_no = 0;
    std::size_t pos = 0;
    while (pos < text.size()) {
        std::size_t end = text.find('\n', pos);
        if (end == std::string::npos) end = text.size();
        std::string_view line(text.data() + pos, end - pos);
        pos = end + 1;
        ++line_no;
        if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
        if (line.empty()) continue;
        if (line_no == 1) {
            if (line.rfind("frame,sequence,", 0) != 0) recording_fail(file, "not a results file (header)");
            continue;
        }
        const auto f = split(line);
        if (f.size() != kFixedColumns + 2 * rows)
            recording_fail(file, "line " + std::to_string(line_no) + ": " + std::to_string(f.size()) + " fields, expected " +
                           std::to_string(kFixedColumns + 2 * rows));
        RecordedResult r;
        r.frame = static_cast<std::int64_t>(to_u64(f[0], file, line_no));
        r.sequence = to_u64(f[1], file, line_no);
        r.camera_frame_id = to_u64(f[2], file, line_no);
        r.engine_frame_id = to_u64(f[3], file, line_no);
        r.capture_time_s = to_double(f[4], file, line_no);
        r.travel_mm = to_double(f[5], file, line_no);
        r.engine_reset = f[6] == "1";
        r.mode = std::string(f[7]);
        r.offset_mm = {to_double(f[8], file, line_no), to_double(f[9], file, line_no)};
        r.spacing_mm = to_double(f[10], file, line_no);
        r.heading_deg = to_double(f[11], file, line_no);
        r.curvature_per_m = to_double(f[12], file, line_no);
        r.confidence = {to_double(f[13], file, line_no), to_double(f[14], file, line_no)};
        r.found = f[15] == "1";
        r.valid = f[16] == "1";
        for (std::size_t line_i = 0; line_i < 2; ++line_i) {
            r.x[line_i].reserve(rows);
            for (std::size_t k = 0; k < rows; ++k)
                r.x[line_i].push_back(to_double(f[kFixedColumns + line_i * rows + k], file, line_no));
        }
        if (r.frame != static_cast<std::int64_t>(out.size()))
            recording_fail(file, "line " + std::to_string(line_no) + ": frame " + std::to_string(r.frame) + " out of order");
        out.push_back(std::move(r));
    }
    return out;
}

std::vector<RecordedResult> load_results(const fs::path& dir, const DatasetMeta& meta) {
    const fs::path p = dir / kResultsFile;
    auto rows = parse_results(read_text_file(p), p.string(), meta.rows.size());
    if (rows.size() != static_cast<std::size_t>(meta.frames))
        recording_fail(p.string(), std::to_string(rows.size()) + " rows, meta.json says " + std::to_string(meta.frames) +
                             " frames");
    return rows;
}

std::string format_engine_state(const vision::EngineState& s) {
    json j;
    j["format"] = "seamtrack-engine-state/1";
    j["mode"] = static_cast<int>(s.mode);
    j["counters"] = {s.poor, s.since_redetect, s.disagree, s.spacing_disagree};
    j["change_over_healthy"] = s.change_over_healthy;
    j["lik_ref"] = hex(s.lik_ref);
    j["lik_ref_valid"] = s.lik_ref_valid;
    if (s.pending_valid) {
        json p = json::array();
        for (double d : s.pending.flat()) p.push_back(hex(d));
        j["pending"] = p;
        j["pending_supported"] = s.pending_supported;
        j["pending_run"] = s.pending_run;
    }
    if (s.rival_run > 0) {
        j["rival_run"] = s.rival_run;
        j["rival_off"] = {hex(s.rival_off[0]), hex(s.rival_off[1])};
    }
    j["rng"] = {hex(s.rng[0]), hex(s.rng[1]), hex(s.rng[2]), hex(s.rng[3])};
    const auto& st = s.stats;
    j["stats"] = {st.frames, st.frames_detecting, st.frames_tracking, st.frames_lost, st.redetections,
                  st.relocks,  st.held,             st.rescues,         st.rescued};
    std::string t;
    t.reserve(16 * s.tracker.size());
    for (double d : s.tracker) t += hex(d);
    j["tracker"] = t;
    return j.dump() + "\n";
}

vision::EngineState parse_engine_state(const std::string& text, const std::string& file) {
    vision::EngineState s;
    try {
        const json j = json::parse(text);
        if (j.at("format").get<std::string>() != "seamtrack-engine-state/1") recording_fail(file, "unsupported format");
        const int mode = j.at("mode").get<int>();
        if (mode < 0 || mode > 2) recording_fail(file, "bad mode");
        s.mode = static_cast<vision::EngineMode>(mode);
        const auto& c = j.at("counters");
        s.poor = c.at(0).get<int>();
        s.since_redetect = c.at(1).get<int>();
        s.disagree = c.at(2).get<int>();
        s.spacing_disagree = c.at(3).get<int>();
        s.change_over_healthy = j.at("change_over_healthy").get<bool>();
        s.lik_ref = unhex_double(j.at("lik_ref").get<std::string>(), file);
        s.lik_ref_valid = j.at("lik_ref_valid").get<bool>();
        // Absent in states written before the acquiring engine kept an unsure pair.
        if (j.contains("pending")) {
            const auto& p = j.at("pending");
            std::array<double, vision::LinePairModel::kFlatSize> f{};
            for (std::size_t i = 0; i < f.size(); ++i) f[i] = unhex_double(p.at(i).get<std::string>(), file);
            s.pending = vision::LinePairModel::from_flat(f.data());
            s.pending_valid = true;
            s.pending_supported = j.at("pending_supported").get<bool>();
            s.pending_run = j.at("pending_run").get<int>();
            if (s.pending_run < 0) recording_fail(file, "bad pending_run");
        }
        // Absent in states written before the track followed a repeating rival, or with none.
        if (j.contains("rival_run")) {
            s.rival_run = j.at("rival_run").get<int>();
            if (s.rival_run < 0) recording_fail(file, "bad rival_run");
            for (std::size_t i = 0; i < 2; ++i)
                s.rival_off[i] = unhex_double(j.at("rival_off").at(i).get<std::string>(), file);
        }
        for (std::size_t i = 0; i < 4; ++i) s.rng[i] = unhex(j.at("rng").at(i).get<std::string>(), file);
        const auto& st = j.at("stats");
        std::uint64_t* dst[] = {&s.stats.frames,       &s.stats.frames_detecting, &s.stats.frames_tracking,
                                &s.stats.frames_lost,  &s.stats.redetections,     &s.stats.relocks,
                                &s.stats.held,         &s.stats.rescues,          &s.stats.rescued};
        for (std::size_t i = 0; i < std::size(dst); ++i) *dst[i] = st.at(i).get<std::uint64_t>();
        const std::string t = j.at("tracker").get<std::string>();
        if (t.size() % 16 != 0) recording_fail(file, "tracker: length not a multiple of 16");
        for (std::size_t i = 0; i < t.size(); i += 16) s.tracker.push_back(unhex_double(t.substr(i, 16), file));
    } catch (const json::exception& e) {
        recording_fail(file, std::string("malformed engine state: ") + e.what());
    }
    return s;
}

std::string recorded_engine_json(const vision::DetectorConfig& det, const vision::TrackingConfig& trk,
                                 double min_confidence) {
    json j;
    j["line_spacing_mm"] = det.line_spacing_mm;
    j["spacing_sigma_rel"] = det.spacing_sigma_rel;
    j["max_line_width_mm"] = det.max_line_width_mm;
    j["max_bevel_width_mm"] = det.max_bevel_width_mm;
    j["torch_row"] = det.torch_row;
    j["seed"] = det.seed;
    j["travel_mm_per_frame"] = trk.travel_mm_per_frame;
    j["min_confidence"] = min_confidence;
    return j.dump();
}

bool load_recorded_engine(const fs::path& dir, const DatasetMeta& meta, RecordedEngine& out) {
    const fs::path p = dir / "meta.json";
    const json root = json::parse(read_text_file(p), nullptr, false);
    if (root.is_discarded() || !root.contains("recording")) return false;
    out.detector.camera = meta.camera;
    out.detector.line_spacing_mm = meta.line_spacing_mm;
    out.detector.torch_row = meta.ref_row;
    try {
        const json& e = root.at("recording").at("engine");
        out.detector.line_spacing_mm = e.at("line_spacing_mm").get<double>();
        out.detector.spacing_sigma_rel = e.at("spacing_sigma_rel").get<double>();
        out.detector.max_line_width_mm = e.at("max_line_width_mm").get<double>();
        out.detector.max_bevel_width_mm = e.at("max_bevel_width_mm").get<double>();
        out.detector.torch_row = e.at("torch_row").get<double>();
        out.detector.seed = e.at("seed").get<std::uint64_t>();
        out.tracking.travel_mm_per_frame = e.at("travel_mm_per_frame").get<double>();
        out.min_confidence = e.at("min_confidence").get<double>();
    } catch (const json::exception& ex) {
        recording_fail(p.string(), std::string("recording.engine: ") + ex.what());
    }
    return true;
}

bool is_recording(const fs::path& dir) {
    std::error_code ec;
    return fs::is_regular_file(dir / kResultsFile, ec) && fs::is_regular_file(dir / "meta.json", ec);
}

}  // namespace seamtrack::eval
