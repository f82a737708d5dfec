// The YAML side of the configuration: parse (strict: unknown keys, duplicate
// keys and wrong types are refused with file:line: key: message), emit, the
// HOST:PORT and camera-source interpretations.
#include "service/config/service_config.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>
#include <system_error>

#include "service/config/config_detail.hpp"

namespace seamtrack::service {

namespace config_detail {

std::string quoted(std::string_view text) {
    std::string out = "\"";
    for (const char c : text) {
        const auto u = static_cast<unsigned char>(c);
        if (c == '"' || c == '\\') {
            out += '\\';
            out += c;
        } else if (c == '\n') {
            out += "\\n";
        } else if (c == '\t') {
            out += "\\t";
        } else if (u < 0x20 || u == 0x7f) {
            static constexpr char kHex[] = "0123456789abcdef";
            out += "\\x";
            out += kHex[u >> 4];
            out += kHex[u & 15];
        } else {
            out += c;
        }
    }
    out += '"';
    return out;
}

std::string format_number(double value) {
    if (std::isnan(value)) return ".nan";
    if (std::isinf(value)) return value > 0 ? ".inf" : "-.inf";
    std::array<char, 64> buf{};
    const auto res = std::to_chars(buf.data(), buf.data() + buf.size(), value);
    return std::string(buf.data(), res.ptr);
}

bool is_ipv4_literal(std::string_view text) {
    int parts = 0;
    std::size_t i = 0;
    while (true) {
        std::size_t j = i;
        while (j < text.size() && text[j] >= '0' && text[j] <= '9') ++j;
        const std::size_t len = j - i;
        if (len == 0 || len > 3) return false;
        if (len > 1 && text[i] == '0') return false;  // no octal-looking parts
        int v = 0;
        std::from_chars(text.data() + i, text.data() + j, v);
        if (v > 255) return false;
        ++parts;
        if (j == text.size()) break;
        if (text[j] != '.' || parts == 4) return false;
        i = j + 1;
    }
    return parts == 4;
}

bool looks_dotted_numeric(std::string_view text) {
    if (text.find('.') == std::string_view::npos) return false;
    return std::all_of(text.begin(), text.end(), [](char c) { return c == '.' || (c >= '0' && c <= '9'); });
}

std::size_t edit_distance(std::string_view a, std::string_view b) {
    std::vector<std::size_t> prev(b.size() + 1), cur(b.size() + 1);
    for (std::size_t j = 0; j <= b.size(); ++j) prev[j] = j;
    for (std::size_t i = 1; i <= a.size(); ++i) {
        cur[0] = i;
        for (std::size_t j = 1; j <= b.size(); ++j) {
            const std::size_t subst = prev[j - 1] + (a[i - 1] == b[j - 1] ? 0 : 1);
            cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, subst});
        }
        std::swap(prev, cur);
    }
    return prev[b.size()];
}

}  // namespace config_detail

using config_detail::format_number;
using config_detail::quoted;

namespace {

const char* node_kind(const YAML::Node& node) {
    switch (node.Type()) {
        case YAML::NodeType::Null: return "nothing";
        case YAML::NodeType::Sequence: return "a list";
        case YAML::NodeType::Map: return "a map";
        case YAML::NodeType::Scalar: return "a scalar";
        case YAML::NodeType::Undefined: break;
    }
    return "nothing";
}

// What was given, for "(got ...)".
std::string given(const YAML::Node& node) {
    if (node.IsScalar()) return quoted(node.Scalar());
    return node_kind(node);
}

bool is_quoted(const YAML::Node& node) { return node.Tag() == "!"; }

// One YAML map being read: remembers which keys were consumed, then refuses the rest.
class Section {
public:
    Section(const YAML::Node& node, std::string path, const std::string& origin)
        : node_(node), path_(std::move(path)), origin_(origin) {
        if (!node_.IsDefined() || node_.IsNull()) return;  // "camera:" alone = defaults
        if (!node_.IsMap()) {
            fail(node_, path_.empty() ? std::string("the top level") : path_,
                 "expected a map of keys (got " + given(node_) + ")");
        }
        std::set<std::string> seen;
        for (const auto& entry : node_) {
            const YAML::Node& key = entry.first;
            if (!key.IsScalar()) fail(key, where(), "keys must be plain names (got " + given(key) + ")");
            if (!seen.insert(key.Scalar()).second) {
                fail(key, where(), "duplicate key " + quoted(key.Scalar()));
            }
        }
    }

    [[noreturn]] void fail(const YAML::Node& at, const std::string& key, const std::string& what) const {
        std::string msg = origin_.empty() ? std::string("configuration") : origin_;
        if (at.Mark().line >= 0) msg += ":" + std::to_string(at.Mark().line + 1);
        msg += ": ";
        if (!key.empty()) msg += key + ": ";
        msg += what;
        throw ConfigError(msg);
    }

    std::string key_path(const char* key) const { return path_.empty() ? std::string(key) : path_ + "." + key; }

    // The node for `key` (marked as known), or an undefined/null node when absent.
    YAML::Node get(const char* key) {
        known_.push_back(key);
        if (!node_.IsDefined() || node_.IsNull()) return YAML::Node();
        for (const auto& entry : node_) {
            if (entry.first.Scalar() == key) return entry.second;
        }
        return YAML::Node();
    }

    // True when `key` is present (its node, possibly null, in `out`); marks it known.
    bool value_node(const char* key, YAML::Node& out) {
        const bool present = has(key);
        out = get(key);
        return present;
    }

    void read(const char* key, double& target) {
        YAML::Node n;
        if (!value_node(key, n)) return;
        if (!n.IsScalar() || is_quoted(n)) fail(n, key_path(key), "expected a number (got " + given(n) + ")");
        std::string_view text = n.Scalar();
        if (!text.empty() && text.front() == '+') text.remove_prefix(1);
        double v = 0;
        const auto res = std::from_chars(text.data(), text.data() + text.size(), v);
        if (res.ec != std::errc() || res.ptr != text.data() + text.size() || text.empty() || !std::isfinite(v)) {
            fail(n, key_path(key), "expected a number (got " + given(n) + ")");
        }
        target = v;
    }

    long long read_integer(const YAML::Node& n, const char* key, long long lo, long long hi, const char* range) {
        if (!n.IsScalar() || is_quoted(n)) fail(n, key_path(key), "expected an integer (got " + given(n) + ")");
        std::string_view text = n.Scalar();
        if (!text.empty() && text.front() == '+') text.remove_prefix(1);
        long long v = 0;
        const auto res = std::from_chars(text.data(), text.data() + text.size(), v);
        if (res.ec == std::errc::result_out_of_range) fail(n, key_path(key), std::string("must be ") + range + " (got " + given(n) + ")");
        if (res.ec != std::errc() || res.ptr != text.data() + text.size() || text.empty()) {
            fail(n, key_path(key), "expected an integer (got " + given(n) + ")");
        }
        if (v < lo || v > hi) fail(n, key_path(key), std::string("must be ") + range + " (got " + given(n) + ")");
        return v;
    }

    // Integers that fit the target type; the range checks proper are validate()'s.
    void read(const char* key, int& target) {
        YAML::Node n;
        if (!value_node(key, n)) return;
        target = static_cast<int>(read_integer(n, key, std::numeric_limits<int>::min(),
                                               std::numeric_limits<int>::max(), "a 32-bit integer"));
    }
    // Unsigned sizes: a negative value is refused here with the range validate() uses.
    void read(const char* key, std::size_t& target, const char* range) {
        YAML::Node n;
        if (!value_node(key, n)) return;
        target = static_cast<std::size_t>(read_integer(n, key, 0, std::numeric_limits<long long>::max(), range));
    }
    void read(const char* key, std::uint64_t& target) {
        YAML::Node n;
        if (!value_node(key, n)) return;
        if (!n.IsScalar() || is_quoted(n)) fail(n, key_path(key), "expected an integer (got " + given(n) + ")");
        std::string_view text = n.Scalar();
        if (!text.empty() && text.front() == '+') text.remove_prefix(1);
        std::uint64_t v = 0;
        const auto res = std::from_chars(text.data(), text.data() + text.size(), v);
        if (res.ec != std::errc() || res.ptr != text.data() + text.size() || text.empty()) {
            fail(n, key_path(key), "expected an integer 0..18446744073709551615 (got " + given(n) + ")");
        }
        target = v;
    }
    void read_ms(const char* key, std::chrono::milliseconds& target) {
        YAML::Node n;
        if (!value_node(key, n)) return;
        target = std::chrono::milliseconds(read_integer(n, key, std::numeric_limits<int>::min(),
                                                        std::numeric_limits<int>::max(), "a 32-bit integer (milliseconds)"));
    }
    void read(const char* key, bool& target) {
        YAML::Node n;
        if (!value_node(key, n)) return;
        bool v = false;
        if (!n.IsScalar() || is_quoted(n) || !YAML::convert<bool>::decode(n, v)) {
            fail(n, key_path(key), "expected true or false (got " + given(n) + ")");
        }
        target = v;
    }
    void read(const char* key, std::string& target) {
        YAML::Node n;
        if (!value_node(key, n)) return;
        if (!n.IsScalar()) fail(n, key_path(key), "expected a string (got " + given(n) + ")");
        target = n.Scalar();
    }
    void read(const char* key, std::vector<std::string>& target) {
        YAML::Node n;
        if (!value_node(key, n)) return;
        if (n.IsNull()) {
            target.clear();
            return;
        }
        if (!n.IsSequence()) fail(n, key_path(key), "expected a list of strings (got " + given(n) + ")");
        std::vector<std::string> out;
        std::size_t i = 0;
        for (const auto& item : n) {
            const std::string item_key = key_path(key) + "[" + std::to_string(i++) + "]";
            if (!item.IsScalar()) fail(item, item_key, "expected a string (got " + given(item) + ")");
            out.push_back(item.Scalar());
        }
        target = std::move(out);
    }
    void read(const char* key, ListenAddress& target) {
        YAML::Node n;
        if (!value_node(key, n)) return;
        if (!n.IsScalar()) {
            fail(n, key_path(key), "expected HOST:PORT with port 1..65535 (got " + given(n) + ")");
        }
        try {
            target = parse_listen(n.Scalar(), key_path(key));
        } catch (const ConfigError& e) {
            fail(n, "", e.what());
        }
    }
    // A sub-map: the returned Section must be finish()ed.
    Section section(const char* key) {
        const bool present = has(key);
        YAML::Node n = get(key);
        return Section(present ? n : YAML::Node(), key_path(key), origin_);
    }

    void finish() const {
        if (!node_.IsDefined() || node_.IsNull()) return;
        for (const auto& entry : node_) {
            const std::string& name = entry.first.Scalar();
            if (std::find(known_.begin(), known_.end(), name) != known_.end()) continue;
            std::string what = "unknown key " + quoted(name);
            std::string best;
            std::size_t best_distance = std::numeric_limits<std::size_t>::max();
            for (const auto& k : known_) {
                const std::size_t d = config_detail::edit_distance(name, k);
                if (d < best_distance) {
                    best_distance = d;
                    best = k;
                }
            }
            if (!best.empty() && best_distance <= std::max<std::size_t>(2, best.size() / 3)) {
                what += " (did you mean " + quoted(best) + "?)";
            } else {
                std::string list;
                for (const auto& k : known_) list += (list.empty() ? "" : ", ") + k;
                what += " (known: " + list + ")";
            }
            fail(entry.first, path_, what);
        }
    }

private:
    std::string where() const { return path_; }
    bool has(const char* key) const {
        if (!node_.IsDefined() || node_.IsNull()) return false;
        for (const auto& entry : node_) {
            if (entry.first.Scalar() == key) return true;
        }
        return false;
    }

    YAML::Node node_;
    std::string path_;
    const std::string& origin_;
    std::vector<std::string> known_;
};

const char* groove_name(vision::GrooveStyle g) { return g == vision::GrooveStyle::kBevel ? "bevel" : "engraved"; }

}  // namespace

std::string to_string(const ListenAddress& address) { return address.host + ":" + std::to_string(address.port); }

bool operator==(const ServiceConfig& a, const ServiceConfig& b) {
    const auto& ga = a.geometry;
    const auto& gb = b.geometry;
    const bool same_geometry = ga.focal_px == gb.focal_px && ga.cx == gb.cx && ga.cy == gb.cy &&
                               ga.height_mm == gb.height_mm && ga.pitch_deg == gb.pitch_deg &&
                               ga.width == gb.width && ga.height == gb.height;
    return same_geometry && a.config_file == b.config_file && a.camera == b.camera &&
           a.simulation == b.simulation && a.engine == b.engine && a.modbus == b.modbus && a.http == b.http &&
           a.recording == b.recording &&
           a.log_level == b.log_level;
}

ListenAddress parse_listen(const std::string& text, const std::string& key) {
    const auto fail = [&]() -> ListenAddress {
        throw ConfigError(key + ": expected HOST:PORT with HOST an IPv4 address or localhost and port 1..65535 "
                                "(0 = ephemeral) (got " + quoted(text) + ")");
    };
    const auto colon = text.rfind(':');
    if (colon == std::string::npos || colon == 0 || colon + 1 == text.size()) return fail();
    const std::string host = text.substr(0, colon);
    const std::string port_text = text.substr(colon + 1);
    if (host != "localhost" && !config_detail::is_ipv4_literal(host)) return fail();
    if (port_text.size() > 5 || !std::all_of(port_text.begin(), port_text.end(), [](char c) { return c >= '0' && c <= '9'; })) {
        return fail();
    }
    const long port = std::stol(port_text);
    if (port > 65535) return fail();
    return ListenAddress{host, static_cast<std::uint16_t>(port)};
}

void set_camera_source(CameraConfig& camera, const std::string& source) {
    camera.source = source;
    camera.address.clear();
    camera.path.clear();
    if (source == "sim") {
        camera.kind = CameraKind::kSimulated;
    } else if (source.rfind("file:", 0) == 0) {
        camera.kind = CameraKind::kFiles;
        camera.path = source.substr(5);
    } else {
        camera.kind = CameraKind::kGigE;  // an IPv4 address or an Aravis device id
        camera.address = source;
    }
}

ServiceConfig parse_config_yaml(const std::string& text, const std::string& origin_in) {
    const std::string origin = origin_in.empty() ? std::string("configuration") : origin_in;
    YAML::Node root;
    try {
        root = YAML::Load(text);
    } catch (const YAML::ParserException& e) {
        throw ConfigError(origin + ":" + std::to_string(e.mark.line + 1) + ":" + std::to_string(e.mark.column + 1) +
                          ": YAML syntax error: " + e.msg);
    } catch (const YAML::Exception& e) {
        throw ConfigError(origin + ": YAML error: " + e.what());
    }

    ServiceConfig cfg;
    cfg.config_file = origin_in;
    try {
        Section top(root, "", origin);
        {
            Section s = top.section("camera");
            auto& c = cfg.camera;
            YAML::Node n;
            if (s.value_node("source", n)) {
                if (!n.IsScalar()) {
                    s.fail(n, "camera.source",
                           "expected sim, file:PATH, an IPv4 address or a device id (got " + given(n) + ")");
                }
                set_camera_source(c, n.Scalar());
            }
            s.read("pixel_format", c.pixel_format);
            s.read("exposure_us", c.exposure_us);
            s.read("gain", c.gain);
            s.read("frame_rate_hz", c.frame_rate_hz);
            {
                Section r = s.section("roi");
                r.read("x", c.roi_x);
                r.read("y", c.roi_y);
                r.read("width", c.roi_width);
                r.read("height", c.roi_height);
                r.finish();
            }
            s.read("packet_size", c.packet_size);
            s.read("buffers", c.buffers);
            s.read_ms("frame_timeout_ms", c.frame_timeout);
            s.read_ms("reconnect_initial_ms", c.reconnect_initial);
            s.read_ms("reconnect_max_ms", c.reconnect_max);
            s.read("loop", c.loop);
            s.finish();
        }
        {
            Section s = top.section("simulation");
            auto& m = cfg.simulation;
            s.read("frame_rate_hz", m.frame_rate_hz);
            s.read("interface_address", m.interface_address);
            s.read("serial", m.serial);
            s.read("ring_frames", m.ring_frames);
            s.read("wobble_mm", m.wobble_mm);
            s.read("seed", m.seed);
            s.read("line_spacing_mm", m.line_spacing_mm);
            s.read("calibration_x_mm", m.calibration_x_mm);
            s.read("heading_deg", m.heading_deg);
            YAML::Node g;
            if (s.value_node("groove", g)) {
                if (g.IsScalar() && g.Scalar() == "engraved") {
                    m.groove = vision::GrooveStyle::kEngraved;
                } else if (g.IsScalar() && g.Scalar() == "bevel") {
                    m.groove = vision::GrooveStyle::kBevel;
                } else {
                    s.fail(g, "simulation.groove", "expected engraved or bevel (got " + given(g) + ")");
                }
            }
            s.read("rust", m.rust);
            s.read("scratches", m.scratches);
            s.read("glare", m.glare);
            s.read("flame", m.flame);
            s.read("noise_sigma", m.noise_sigma);
            s.finish();
        }
        {
            Section s = top.section("geometry");
            auto& g = cfg.geometry;
            s.read("focal_px", g.focal_px);
            s.read("cx", g.cx);
            s.read("cy", g.cy);
            s.read("height_mm", g.height_mm);
            s.read("pitch_deg", g.pitch_deg);
            s.read("width", g.width);
            s.read("height", g.height);
            s.finish();
        }
        {
            Section s = top.section("engine");
            auto& e = cfg.engine;
            s.read("expected_spacing_mm", e.expected_spacing_mm);
            s.read("spacing_sigma_rel", e.spacing_sigma_rel);
            s.read("torch_row", e.torch_row);
            s.read("travel_mm_per_frame", e.travel_mm_per_frame);
            s.read("seed", e.seed);
            s.read("threads", e.threads);
            s.read_ms("stall_limit_ms", e.stall_limit);
            s.finish();
        }
        {
            Section s = top.section("modbus");
            auto& m = cfg.modbus;
            s.read("listen", m.listen);
            s.read_ms("stale_limit_ms", m.stale_limit);
            s.read("max_connections", m.max_connections, "1..1024");
            s.read("float_word_order", m.float_word_order);
            s.read("allowed_clients", m.allowed_clients);
            s.finish();
        }
        {
            Section s = top.section("http");
            auto& h = cfg.http;
            s.read("listen", h.listen);
            s.read("max_connections", h.max_connections, "1..1024");
            s.read_ms("request_timeout_ms", h.request_timeout);
            s.read("max_request_bytes", h.max_request_bytes, "512..1048576");
            s.read("snapshot_quality", h.snapshot_quality);
            s.finish();
        }
        {
            Section s = top.section("recording");
            auto& rc = cfg.recording;
            s.read("dir", rc.dir);
            s.read("on_invalid", rc.on_invalid);
            s.read_ms("every_ms", rc.every);
            s.read_ms("min_interval_ms", rc.min_interval);
            s.read("keep", rc.keep, "1..100000");
            s.finish();
        }
        top.read("log_level", cfg.log_level);
        top.finish();
    } catch (const YAML::Exception& e) {  // should not happen: every access is checked
        throw ConfigError(origin + ": " + e.what());
    }
    return cfg;
}

ServiceConfig load_config_file(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) {
        const int err = errno;
        throw ConfigError(path + ": cannot read the configuration file (" + std::strerror(err) + ")");
    }
    std::ostringstream text;
    text << in.rdbuf();
    if (in.bad()) throw ConfigError(path + ": cannot read the configuration file (read error)");
    return parse_config_yaml(text.str(), path);
}

std::string to_yaml(const ServiceConfig& cfg) {
    std::ostringstream o;
    const auto num = [](double v) { return format_number(v); };
    const auto ms = [](std::chrono::milliseconds v) { return std::to_string(v.count()); };
    const auto& c = cfg.camera;
    o << "camera:\n"
      << "  source: " << quoted(c.source) << "\n"
      << "  pixel_format: " << quoted(c.pixel_format) << "\n"
      << "  exposure_us: " << num(c.exposure_us) << "\n"
      << "  gain: " << num(c.gain) << "\n"
      << "  frame_rate_hz: " << num(c.frame_rate_hz) << "\n"
      << "  roi: {x: " << c.roi_x << ", y: " << c.roi_y << ", width: " << c.roi_width << ", height: " << c.roi_height
      << "}\n"
      << "  packet_size: " << c.packet_size << "\n"
      << "  buffers: " << c.buffers << "\n"
      << "  frame_timeout_ms: " << ms(c.frame_timeout) << "\n"
      << "  reconnect_initial_ms: " << ms(c.reconnect_initial) << "\n"
      << "  reconnect_max_ms: " << ms(c.reconnect_max) << "\n"
      << "  loop: " << (c.loop ? "true" : "false") << "\n";
    const auto& s = cfg.simulation;
    o << "simulation:\n"
      << "  frame_rate_hz: " << num(s.frame_rate_hz) << "\n"
      << "  interface_address: " << quoted(s.interface_address) << "\n"
      << "  serial: " << quoted(s.serial) << "\n"
      << "  ring_frames: " << s.ring_frames << "\n"
      << "  wobble_mm: " << num(s.wobble_mm) << "\n"
      << "  seed: " << s.seed << "\n"
      << "  line_spacing_mm: " << num(s.line_spacing_mm) << "\n"
      << "  calibration_x_mm: " << num(s.calibration_x_mm) << "\n"
      << "  heading_deg: " << num(s.heading_deg) << "\n"
      << "  groove: " << groove_name(s.groove) << "\n"
      << "  rust: " << num(s.rust) << "\n"
      << "  scratches: " << num(s.scratches) << "\n"
      << "  glare: " << num(s.glare) << "\n"
      << "  flame: " << num(s.flame) << "\n"
      << "  noise_sigma: " << num(s.noise_sigma) << "\n";
    const auto& g = cfg.geometry;
    o << "geometry:\n"
      << "  focal_px: " << num(g.focal_px) << "\n"
      << "  cx: " << num(g.cx) << "\n"
      << "  cy: " << num(g.cy) << "\n"
      << "  height_mm: " << num(g.height_mm) << "\n"
      << "  pitch_deg: " << num(g.pitch_deg) << "\n"
      << "  width: " << g.width << "\n"
      << "  height: " << g.height << "\n";
    const auto& e = cfg.engine;
    o << "engine:\n"
      << "  expected_spacing_mm: " << num(e.expected_spacing_mm) << "\n"
      << "  spacing_sigma_rel: " << num(e.spacing_sigma_rel) << "\n"
      << "  torch_row: " << num(e.torch_row) << "\n"
      << "  travel_mm_per_frame: " << num(e.travel_mm_per_frame) << "\n"
      << "  seed: " << e.seed << "\n"
      << "  threads: " << e.threads << "\n"
      << "  stall_limit_ms: " << ms(e.stall_limit) << "\n";
    const auto& m = cfg.modbus;
    o << "modbus:\n"
      << "  listen: " << quoted(to_string(m.listen)) << "\n"
      << "  stale_limit_ms: " << ms(m.stale_limit) << "\n"
      << "  max_connections: " << m.max_connections << "\n"
      << "  float_word_order: " << quoted(m.float_word_order) << "\n"
      << "  allowed_clients: [";
    for (std::size_t i = 0; i < m.allowed_clients.size(); ++i) o << (i ? ", " : "") << quoted(m.allowed_clients[i]);
    o << "]\n";
    const auto& h = cfg.http;
    o << "http:\n"
      << "  listen: " << quoted(to_string(h.listen)) << "\n"
      << "  max_connections: " << h.max_connections << "\n"
      << "  request_timeout_ms: " << ms(h.request_timeout) << "\n"
      << "  max_request_bytes: " << h.max_request_bytes << "\n"
      << "  snapshot_quality: " << h.snapshot_quality << "\n";
    const auto& rc = cfg.recording;
    o << "recording:\n"
      << "  dir: " << quoted(rc.dir) << "\n"
      << "  on_invalid: " << (rc.on_invalid ? "true" : "false") << "\n"
      << "  every_ms: " << ms(rc.every) << "\n"
      << "  min_interval_ms: " << ms(rc.min_interval) << "\n"
      << "  keep: " << rc.keep << "\n";
    o << "log_level: " << quoted(cfg.log_level) << "\n";
    return o.str();
}

}  // namespace seamtrack::service
