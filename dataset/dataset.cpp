#include "dataset/dataset.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>
#include <system_error>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

namespace seamtrack::eval {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// Messages must stay on one line: the CLI prints exactly one stderr line.
std::string one_line(std::string s) {
    for (char& c : s)
        if (c == '\n' || c == '\r') c = ' ';
    return s;
}

[[noreturn]] void fail(const std::string& file, const std::string& what) {
    throw DatasetError(file + ": " + what);
}

std::string_view trim(std::string_view s) {
    while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
    while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
    return s;
}

// Python float() accepts surrounding blanks, a leading '+', inf/nan words and
// overflows to inf; from_chars alone does not, so cover those cases here.
bool parse_double(std::string_view s, double& out) {
    s = trim(s);
    if (s.size() > 1 && s.front() == '+' && s[1] != '-' && s[1] != '+') s.remove_prefix(1);
    if (s.empty()) return false;
    const char* b = s.data();
    const char* e = b + s.size();
    auto [p, ec] = std::from_chars(b, e, out);
    if (p != e) return false;
    if (ec == std::errc::result_out_of_range) {
        const std::string copy(s);  // strtod gives the IEEE result (inf / 0 / subnormal)
        out = std::strtod(copy.c_str(), nullptr);
        return true;
    }
    return ec == std::errc();
}

bool parse_int64(std::string_view s, std::int64_t& out) {
    s = trim(s);
    if (s.size() > 1 && s.front() == '+' && s[1] != '-') s.remove_prefix(1);
    if (s.empty()) return false;
    auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
    return ec == std::errc() && p == s.data() + s.size();
}

struct CsvRecord {
    std::size_t line = 0;  // 1-based line where the record starts
    std::vector<std::string> fields;
};

// RFC 4180 subset as read by Python's csv module: ',' separator, '"' quoting
// with "" escapes, \n or \r\n endings; blank lines skipped.
std::vector<CsvRecord> split_csv(std::string_view text, const std::string& file) {
    if (text.size() >= 3 && text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);
    std::vector<CsvRecord> out;
    CsvRecord rec;
    std::string field;
    std::size_t line = 1;
    rec.line = 1;
    bool in_quotes = false, quoted_field = false, after_quote = false, any = false;
    auto end_field = [&] {
        rec.fields.push_back(std::move(field));
        field.clear();
        quoted_field = after_quote = false;
    };
    auto end_record = [&] {
        if (any || !rec.fields.empty()) {
            end_field();
            out.push_back(std::move(rec));
        }
        rec = CsvRecord{};
        field.clear();
        any = false;
        quoted_field = after_quote = false;
    };
    for (std::size_t i = 0; i < text.size(); ++i) {
        const char c = text[i];
        if (in_quotes) {
            if (c == '"') {
                if (i + 1 < text.size() && text[i + 1] == '"') {
                    field.push_back('"');
                    ++i;
                } else {
                    in_quotes = false;
                    after_quote = true;
                }
            } else {
                if (c == '\n') ++line;
                field.push_back(c);
            }
            continue;
        }
        if (c == ',') {
            end_field();
            any = true;
        } else if (c == '\n' || c == '\r') {
            if (c == '\r' && i + 1 < text.size() && text[i + 1] == '\n') ++i;
            end_record();
            ++line;
            rec.line = line;
        } else if (c == '"' && field.empty() && !quoted_field) {
            in_quotes = quoted_field = any = true;
        } else {
            if (after_quote) fail(file, "line " + std::to_string(line) + ": text after a closing quote");
            if (c == '\0') fail(file, "line " + std::to_string(line) + ": NUL byte (not a text file?)");
            field.push_back(c);
            any = true;
        }
    }
    if (in_quotes) fail(file, "line " + std::to_string(rec.line) + ": unterminated quoted field");
    end_record();
    return out;
}

// Typed access to meta.json keys with errors naming the file and key.
struct MetaReader {
    const json& root;
    const std::string& file;

    const json& need(const json& obj, const char* key, const std::string& path) const {
        auto it = obj.find(key);
        if (it == obj.end()) fail(file, "required key '" + path + "' is missing");
        return *it;
    }
    double number(const json& v, const std::string& path) const {
        if (!v.is_number()) fail(file, "key '" + path + "' must be a number");
        const double d = v.get<double>();
        if (!std::isfinite(d)) fail(file, "key '" + path + "' must be finite");
        return d;
    }
    int integer(const json& v, const std::string& path) const {
        if (!v.is_number()) fail(file, "key '" + path + "' must be an integer");
        const double d = v.get<double>();
        if (!std::isfinite(d) || d != std::floor(d) || std::fabs(d) > 1e9)
            fail(file, "key '" + path + "' must be an integer (got " + v.dump() + ")");
        return static_cast<int>(d);
    }
    double num_key(const char* key) const { return number(need(root, key, key), key); }
    int int_key(const char* key) const { return integer(need(root, key, key), key); }
};

std::uint32_t crc32(const unsigned char* p, std::size_t n, std::uint32_t crc = 0xFFFFFFFFu) {
    static const auto table = [] {
        std::array<std::uint32_t, 256> t{};
        for (std::uint32_t i = 0; i < 256; ++i) {
            std::uint32_t c = i;
            for (int k = 0; k < 8; ++k) c = (c & 1u) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
            t[i] = c;
        }
        return t;
    }();
    for (std::size_t i = 0; i < n; ++i) crc = table[(crc ^ p[i]) & 0xFFu] ^ (crc >> 8);
    return crc;
}

std::uint32_t be32(const unsigned char* p) {
    return (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) | p[3];
}

// Walks the PNG chunk structure and checks every CRC before libpng sees the
// bytes: libpng prints its own "libpng error" line on corrupt input, which
// would break the one-line error contract. Returns an empty string when fine.
std::string png_problem(const std::string& bytes) {
    static const unsigned char sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
    const auto* d = reinterpret_cast<const unsigned char*>(bytes.data());
    const std::size_t n = bytes.size();
    if (n < 8 || std::memcmp(d, sig, 8) != 0) return "not a PNG file";
    std::size_t pos = 8;
    bool first = true;
    while (true) {
        if (n - pos < 12) return "truncated PNG (no IEND chunk)";
        const std::uint32_t len = be32(d + pos);
        if (len > n - pos - 12) return "truncated PNG (chunk runs past end of file)";
        const unsigned char* type = d + pos + 4;
        if (first && std::memcmp(type, "IHDR", 4) != 0) return "corrupt PNG (first chunk is not IHDR)";
        first = false;
        const std::uint32_t want = be32(d + pos + 8 + len);
        if ((crc32(type, len + 4) ^ 0xFFFFFFFFu) != want) return "corrupt PNG (chunk CRC mismatch)";
        pos += 12 + len;
        if (std::memcmp(type, "IEND", 4) == 0) return "";
    }
}

}  // namespace

DatasetError::DatasetError(const std::string& msg) : std::runtime_error(one_line(msg)) {}

int line_index(std::string_view name) {
    for (std::size_t i = 0; i < kLineNames.size(); ++i)
        if (kLineNames[i] == name) return static_cast<int>(i);
    return -1;
}

std::string read_text_file(const fs::path& path) {
    std::error_code ec;
    const auto st = fs::status(path, ec);
    if (ec || !fs::exists(st)) fail(path.string(), "missing");
    if (!fs::is_regular_file(st)) fail(path.string(), "not a regular file");
    std::ifstream in(path, std::ios::binary);
    if (!in) fail(path.string(), "cannot open for reading");
    std::ostringstream ss;
    ss << in.rdbuf();
    if (in.bad()) fail(path.string(), "read error");
    return ss.str();
}

void write_text_file(const fs::path& path, std::string_view text) {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    if (!out) throw std::runtime_error(path.string() + ": cannot open for writing");
    out.write(text.data(), static_cast<std::streamsize>(text.size()));
    out.close();
    if (!out) throw std::runtime_error(path.string() + ": write failed");
}

DatasetMeta parse_meta(const std::string& text, const std::string& file) {
    json root;
    try {
        root = json::parse(text);
    } catch (const json::exception& e) {
        fail(file, std::string("malformed JSON: ") + e.what());
    }
    if (!root.is_object()) fail(file, "top level must be a JSON object");
    const MetaReader r{root, file};
    DatasetMeta m;

    if (auto it = root.find("format"); it != root.end()) {
        if (!it->is_string()) fail(file, "key 'format' must be a string");
        const auto f = it->get<std::string>();
        if (f.rfind("seam-dataset/1", 0) != 0) fail(file, "unsupported format '" + f + "' (need seam-dataset/1)");
    }
    if (auto it = root.find("name"); it != root.end()) {
        if (!it->is_string()) fail(file, "key 'name' must be a string");
        m.name = it->get<std::string>();
    }
    m.width = r.int_key("width");
    m.height = r.int_key("height");
    if (m.width < 16 || m.height < 16 || m.width > 8192 || m.height > 8192)
        fail(file, "width/height " + std::to_string(m.width) + "x" + std::to_string(m.height) +
                       " outside 16..8192");
    m.frames = r.int_key("frames");
    if (m.frames < 1) fail(file, "key 'frames' must be >= 1");
    if (auto it = root.find("fps"); it != root.end()) {
        m.fps = r.number(*it, "fps");
        if (!(m.fps > 0)) fail(file, "key 'fps' must be > 0");
    }
    if (auto it = root.find("travel_mm_per_frame"); it != root.end())
        m.travel_mm_per_frame = r.number(*it, "travel_mm_per_frame");

    const json& rows = r.need(root, "rows", "rows");
    if (!rows.is_array() || rows.empty()) fail(file, "key 'rows' must be a non-empty array of integers");
    std::set<int> seen;
    for (std::size_t i = 0; i < rows.size(); ++i) {
        const std::string key = "rows[" + std::to_string(i) + "]";
        const int y = r.integer(rows[i], key);
        if (y < 0 || y >= m.height) fail(file, "key '" + key + "' = " + std::to_string(y) + " outside the image");
        if (!seen.insert(y).second) fail(file, "key '" + key + "' = " + std::to_string(y) + " repeated");
        m.rows.push_back(y);
    }

    if (auto it = root.find("lines"); it != root.end()) {
        const json want = json::array({"calibration", "groove"});
        if (*it != want) fail(file, "key 'lines' must be [\"calibration\", \"groove\"]");
    }

    const json& cam = r.need(root, "camera", "camera");
    if (!cam.is_object()) fail(file, "key 'camera' must be an object");
    m.camera.focal_px = r.number(r.need(cam, "focal_px", "camera.focal_px"), "camera.focal_px");
    m.camera.cx = r.number(r.need(cam, "cx", "camera.cx"), "camera.cx");
    m.camera.cy = r.number(r.need(cam, "cy", "camera.cy"), "camera.cy");
    m.camera.height_mm = r.number(r.need(cam, "height_mm", "camera.height_mm"), "camera.height_mm");
    m.camera.pitch_deg = r.number(r.need(cam, "pitch_deg", "camera.pitch_deg"), "camera.pitch_deg");
    m.camera.width = m.width;
    m.camera.height = m.height;
    if (const char* why = m.camera.invalid_reason(); why && *why) fail(file, std::string("camera: ") + why);

    m.line_spacing_mm = r.num_key("line_spacing_mm");
    if (!(m.line_spacing_mm > 0)) fail(file, "key 'line_spacing_mm' must be > 0");
    m.ref_row = r.int_key("ref_row");
    if (m.ref_row < 0 || m.ref_row >= m.height) fail(file, "key 'ref_row' outside the image");
    m.mm_per_px_at_ref = r.num_key("mm_per_px_at_ref");
    if (!(m.mm_per_px_at_ref > 0)) fail(file, "key 'mm_per_px_at_ref' must be > 0");
    if (auto it = root.find("plate_truth"); it != root.end()) {
        if (!it->is_string()) fail(file, "key 'plate_truth' must be a string (a file name)");
        m.plate_truth = it->get<std::string>();
        // A plain file name inside the dataset folder: nothing to climb out with.
        const fs::path p(m.plate_truth);
        if (m.plate_truth.empty() || p.has_parent_path() || p.is_absolute() || m.plate_truth == "." ||
            m.plate_truth == ".." || m.plate_truth.find('\0') != std::string::npos)
            fail(file, "key 'plate_truth' must be a plain file name in the dataset folder");
    }
    return m;
}

json meta_json(const DatasetMeta& m) {
    json j;
    j["format"] = "seam-dataset/1";
    j["name"] = m.name;
    j["width"] = m.width;
    j["height"] = m.height;
    if (m.fps > 0) j["fps"] = m.fps;
    j["frames"] = m.frames;
    j["rows"] = m.rows;
    j["lines"] = kLineNames;
    j["camera"] = {{"focal_px", m.camera.focal_px},
                   {"cx", m.camera.cx},
                   {"cy", m.camera.cy},
                   {"height_mm", m.camera.height_mm},
                   {"pitch_deg", m.camera.pitch_deg}};
    j["travel_mm_per_frame"] = m.travel_mm_per_frame;
    j["line_spacing_mm"] = m.line_spacing_mm;
    j["ref_row"] = m.ref_row;
    j["mm_per_px_at_ref"] = m.mm_per_px_at_ref;
    if (!m.plate_truth.empty()) j["plate_truth"] = m.plate_truth;
    return j;
}

DatasetMeta load_meta(const fs::path& dir) {
    std::error_code ec;
    if (!fs::exists(dir, ec)) fail(dir.string(), "no such dataset directory");
    if (!fs::is_directory(dir, ec)) fail(dir.string(), "not a directory (need a dataset folder)");
    const fs::path file = dir / "meta.json";
    DatasetMeta m = parse_meta(read_text_file(file), file.string());
    if (m.name.empty()) {
        fs::path p = dir.lexically_normal();
        if (p.filename().empty()) p = p.parent_path();  // trailing slash
        m.name = p.filename().string();
    }
    return m;
}

std::vector<std::string> row_columns(const std::vector<int>& rows) {
    std::vector<std::string> out;
    out.reserve(rows.size());
    for (int r : rows) {
        std::string c(1, 'y');  // built by append: "y" + to_string trips a GCC 12 -Wrestrict false positive
        c += std::to_string(r);
        out.push_back(std::move(c));
    }
    return out;
}

// A data record's prefix for its errors ("line N: "); it must have one field per header column.
std::string checked_record(const CsvRecord& rec, std::size_t columns, const std::string& file) {
    std::string where = "line " + std::to_string(rec.line) + ": ";
    if (rec.fields.size() != columns)
        fail(file, where + "expected " + std::to_string(columns) + " fields, got " + std::to_string(rec.fields.size()) +
                       " (truncated or malformed row)");
    return where;
}

std::int64_t frame_cell(const std::string& cell, const std::string& where, const std::string& file) {
    std::int64_t frame = 0;
    if (!parse_int64(cell, frame)) fail(file, where + "frame '" + cell + "' is not an integer");
    return frame;
}

// A position or plate-truth cell: empty = NaN (not measured / not in view).
double number_cell(const std::string& cell, std::string_view column, const std::string& where,
                   const std::string& file) {
    double v = std::numeric_limits<double>::quiet_NaN();
    if (!trim(cell).empty() && !parse_double(cell, v))
        fail(file, where + "column " + std::string(column) + ": '" + cell + "' is not a number");
    return v;
}

SeamTable parse_table(const std::string& text, const std::string& file) {
    const auto recs = split_csv(text, file);
    if (recs.empty()) fail(file, "empty file (no header)");
    const auto& header = recs.front().fields;
    std::set<std::string> names;
    int col_frame = -1, col_line = -1, col_conf = -1;
    std::vector<int> ycols;
    SeamTable t;
    for (std::size_t i = 0; i < header.size(); ++i) {
        const std::string& h = header[i];
        if (!names.insert(h).second) fail(file, "header: column '" + h + "' repeated");
        if (h == "frame") col_frame = static_cast<int>(i);
        else if (h == "line") col_line = static_cast<int>(i);
        else if (h == "confidence") col_conf = static_cast<int>(i);
        else if (!h.empty() && h[0] == 'y') {
            ycols.push_back(static_cast<int>(i));
            t.columns.push_back(h);
        }
    }
    if (col_frame < 0 || col_line < 0) fail(file, "header must contain 'frame' and 'line' columns");
    t.has_confidence = col_conf >= 0;

    for (std::size_t ri = 1; ri < recs.size(); ++ri) {
        const auto& rec = recs[ri];
        const std::string where = checked_record(rec, header.size(), file);
        const std::int64_t frame = frame_cell(rec.fields[col_frame], where, file);
        const int line = line_index(rec.fields[col_line]);
        if (line < 0) fail(file, where + "unknown line '" + rec.fields[col_line] + "'");
        SeamEntry e;
        if (col_conf >= 0) {
            // score.py: float(cell or 0)
            const std::string_view c = trim(rec.fields[col_conf]);
            if (c.empty()) e.confidence = 0.0;
            else if (!parse_double(c, e.confidence))
                fail(file, where + "confidence '" + rec.fields[col_conf] + "' is not a number");
        } else {
            e.confidence = 0.0;  // score.py: row.get("confidence") or 0
        }
        e.x.reserve(ycols.size());
        for (std::size_t k = 0; k < ycols.size(); ++k)
            e.x.push_back(number_cell(rec.fields[ycols[k]], t.columns[k], where, file));
        t.entries[{frame, line}] = std::move(e);
    }
    return t;
}

SeamTable read_table(const fs::path& path) { return parse_table(read_text_file(path), path.string()); }

std::string format_number(double v, int decimals) {
    if (std::isnan(v)) return "";
    char buf[128];
    std::to_chars_result r{};
    if (decimals < 0) r = std::to_chars(buf, buf + sizeof buf, v);
    else r = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::fixed, std::min(decimals, 17));
    if (r.ec != std::errc()) {  // only for absurd magnitudes in fixed form
        r = std::to_chars(buf, buf + sizeof buf, v);
    }
    return std::string(buf, r.ptr);
}

std::string format_table(const SeamTable& table, int decimals) {
    std::string out = "frame,line";
    if (table.has_confidence) out += ",confidence";
    for (const auto& c : table.columns) out += "," + c;
    out += "\n";
    for (const auto& [key, e] : table.entries) {
        out += std::to_string(key.first);
        out += ',';
        out += kLineNames.at(static_cast<std::size_t>(key.second));
        if (table.has_confidence) {
            out += ',';
            // An empty confidence cell reads as 0 (score.py: float(cell or 0)), so a
            // NaN confidence is written as "nan" to read back as NaN.
            out += std::isnan(e.confidence) ? std::string("nan") : format_number(e.confidence, -1);
        }
        for (std::size_t k = 0; k < table.columns.size(); ++k) {
            out += ',';
            if (k < e.x.size()) out += format_number(e.x[k], decimals);
        }
        out += '\n';
    }
    return out;
}

void write_table(const fs::path& path, const SeamTable& table, int decimals) {
    write_text_file(path, format_table(table, decimals));
}

SeamTable load_truth(const fs::path& dir, const DatasetMeta& meta) {
    const fs::path file = dir / "truth.csv";
    const std::string fname = file.string();
    SeamTable t = read_table(file);
    if (t.columns != row_columns(meta.rows))
        fail(fname, "position columns do not match meta.json rows (need y<r> for each row, in order)");
    if (t.entries.empty()) fail(fname, "no data rows");
    for (std::int64_t f = 0; f < meta.frames; ++f)
        for (int line = 0; line < 2; ++line)
            if (!t.entries.count({f, line}))
                fail(fname, "no row for frame " + std::to_string(f) + " line " +
                                std::string(kLineNames[static_cast<std::size_t>(line)]) + " (truncated?)");
    for (const auto& [key, e] : t.entries) {
        if (key.first < 0 || key.first >= meta.frames)
            fail(fname, "frame " + std::to_string(key.first) + " outside 0.." + std::to_string(meta.frames - 1));
        (void)e;
    }
    return t;
}

PlateTruthTable parse_plate_truth(const std::string& text, const std::string& file, int frames) {
    const auto recs = split_csv(text, file);
    if (recs.empty()) fail(file, "empty file (no header)");
    const auto& header = recs.front().fields;
    std::array<int, kPlateTruthColumns.size()> col;
    col.fill(-1);
    std::set<std::string> names;
    for (std::size_t i = 0; i < header.size(); ++i) {
        if (!names.insert(header[i]).second) fail(file, "header: column '" + header[i] + "' repeated");
        for (std::size_t k = 0; k < kPlateTruthColumns.size(); ++k)
            if (header[i] == kPlateTruthColumns[k]) col[k] = static_cast<int>(i);
    }
    for (std::size_t k = 0; k < kPlateTruthColumns.size(); ++k)
        if (col[k] < 0) fail(file, "header: column '" + std::string(kPlateTruthColumns[k]) + "' is missing");
    PlateTruthTable t;
    for (std::size_t ri = 1; ri < recs.size(); ++ri) {
        const auto& rec = recs[ri];
        const std::string where = checked_record(rec, header.size(), file);
        const std::int64_t frame = frame_cell(rec.fields[col[0]], where, file);
        if (frame < 0 || frame >= frames)
            fail(file, where + "frame " + std::to_string(frame) + " outside 0.." + std::to_string(frames - 1));
        std::array<double, 5> v{};
        for (std::size_t k = 1; k < kPlateTruthColumns.size(); ++k)
            v[k - 1] = number_cell(rec.fields[col[k]], kPlateTruthColumns[k], where, file);
        PlateTruthRow row;
        row.offset_mm = {v[0], v[1]};
        row.spacing_mm = v[2];
        row.heading_deg = v[3];
        row.curvature_per_m = v[4];
        if (!t.frames.emplace(frame, row).second) fail(file, where + "frame " + std::to_string(frame) + " repeated");
    }
    return t;
}

std::optional<PlateTruthTable> load_plate_truth(const fs::path& dir, const DatasetMeta& meta) {
    const fs::path file = dir / (meta.plate_truth.empty() ? std::string(kPlateTruthFile) : meta.plate_truth);
    std::error_code ec;
    // Optional: only a file meta.json does not name may be absent.
    if (meta.plate_truth.empty() && !fs::exists(fs::symlink_status(file, ec))) return std::nullopt;
    const std::string fname = file.string();
    PlateTruthTable t = parse_plate_truth(read_text_file(file), fname, meta.frames);
    for (std::int64_t f = 0; f < meta.frames; ++f)
        if (!t.frames.count(f)) fail(fname, "no row for frame " + std::to_string(f) + " (truncated?)");
    t.row = meta.ref_row;
    return t;
}

std::string format_plate_truth(const PlateTruthTable& table) {
    std::string out;
    for (std::size_t k = 0; k < kPlateTruthColumns.size(); ++k) {
        if (k) out += ',';
        out += kPlateTruthColumns[k];
    }
    out += '\n';
    for (const auto& [frame, r] : table.frames) {
        out += std::to_string(frame);
        for (double v : {r.offset_mm[0], r.offset_mm[1], r.spacing_mm, r.heading_deg, r.curvature_per_m}) {
            out += ',';
            out += format_number(v, -1);
        }
        out += '\n';
    }
    return out;
}

void write_plate_truth(const fs::path& path, const PlateTruthTable& table) {
    write_text_file(path, format_plate_truth(table));
}

fs::path frame_path(const fs::path& dir, std::uint64_t n) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%06llu.png", static_cast<unsigned long long>(n));
    return dir / "frames" / buf;
}

void check_frame_files(const fs::path& dir, const DatasetMeta& meta) {
    const fs::path fdir = dir / "frames";
    std::error_code ec;
    if (!fs::is_directory(fdir, ec)) fail(fdir.string(), "missing frames directory");
    std::size_t count = 0;
    for (fs::directory_iterator it(fdir, ec), end; !ec && it != end; it.increment(ec))
        if (it->path().extension() == ".png") ++count;
    if (ec) fail(fdir.string(), "cannot list: " + ec.message());
    for (int n = 0; n < meta.frames; ++n) {
        const fs::path p = frame_path(dir, static_cast<std::uint64_t>(n));
        if (!fs::is_regular_file(p, ec))
            fail(p.string(), "missing (meta.json says " + std::to_string(meta.frames) + " frames)");
    }
    if (count != static_cast<std::size_t>(meta.frames))
        fail(fdir.string(), std::to_string(count) + " PNG files, meta.json says " + std::to_string(meta.frames) +
                                " frames");
}

cv::Mat load_frame(const fs::path& dir, const DatasetMeta& meta, std::uint64_t n) {
    const fs::path p = frame_path(dir, n);
    const std::string name = p.string();
    const std::string bytes = read_text_file(p);
    if (bytes.empty()) fail(name, "empty file");
    if (const std::string why = png_problem(bytes); !why.empty()) fail(name, why);
    cv::Mat img;
    try {
        const cv::Mat buf(1, static_cast<int>(std::min<std::size_t>(bytes.size(), std::numeric_limits<int>::max())),
                          CV_8UC1, const_cast<char*>(bytes.data()));
        img = cv::imdecode(buf, cv::IMREAD_UNCHANGED);
    } catch (const cv::Exception& e) {
        fail(name, std::string("cannot decode image: ") + e.what());
    }
    if (img.empty()) fail(name, "cannot decode image (corrupt or not a PNG)");
    if (img.depth() != CV_8U) fail(name, "not 8-bit (the format requires 8-bit grayscale)");
    if (img.channels() != 1)
        fail(name, std::to_string(img.channels()) + "-channel image; the format requires 8-bit grayscale (not converted)");
    if (img.cols != meta.width || img.rows != meta.height)
        fail(name, "size " + std::to_string(img.cols) + "x" + std::to_string(img.rows) + ", meta.json says " +
                       std::to_string(meta.width) + "x" + std::to_string(meta.height));
    return img;
}

}  // namespace seamtrack::eval
