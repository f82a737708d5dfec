// The YAML side of the configuration: parse (strict: unknown keys, duplicate
// keys and wrong types are refused with file:line: key: message), emit, the
// HOST:PORT and camera-source interpretations. Which keys exist, where and of
// what type comes from the key table (config_keys.cpp).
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
#include <variant>

#include "service/config/config_detail.hpp"
#include "service/config/config_keys.hpp"

namespace seamtrack::service {

namespace config_detail {

std::string quote_value(std::string_view text) {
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

using config_detail::quote_value;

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
    if (node.IsScalar()) return quote_value(node.Scalar());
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
                fail(key, where(), "duplicate key " + quote_value(key.Scalar()));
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
        known_.emplace_back(key);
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

    long long read_integer(const YAML::Node& n, const char* key, long long lo, long long hi, const char* range) const {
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
            std::string what = "unknown key " + quote_value(name);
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
                what += " (did you mean " + quote_value(best) + "?)";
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

template <class... F>
struct Overloaded : F... {
    using F::operator()...;
};
template <class... F>
Overloaded(F...) -> Overloaded<F...>;

// A scalar that is one of `names` (in enum order), or refused.
template <class E, std::size_t N>
void read_choice(Section& s, const char* name, E& target, const std::array<const char*, N>& names, const char* what) {
    YAML::Node n;
    if (!s.value_node(name, n)) return;
    for (std::size_t i = 0; i < N; ++i) {
        if (n.IsScalar() && n.Scalar() == names[i]) {
            target = static_cast<E>(i);
            return;
        }
    }
    s.fail(n, s.key_path(name), std::string("expected ") + what + " (got " + given(n) + ")");
}

// One value, read with the reader of its type (`range`: for the message of a count).
void read_value(Section& s, const char* name, const ValueRange& range, const ValueRef& ref) {
    std::visit(Overloaded{
                   [&](double* v) { s.read(name, *v); },
                   [&](int* v) { s.read(name, *v); },
                   [&](SeedRef v) { s.read(name, *v.value); },
                   [&](CountRef v) {
                       const std::string text = std::to_string(static_cast<long long>(range.lo)) + ".." +
                                                std::to_string(static_cast<long long>(range.hi));
                       s.read(name, *v.value, text.c_str());
                   },
                   [&](std::chrono::milliseconds* v) { s.read_ms(name, *v); },
                   [&](bool* v) { s.read(name, *v); },
                   [&](std::string* v) { s.read(name, *v); },
                   [&](std::vector<std::string>* v) { s.read(name, *v); },
                   [&](ListenAddress* v) { s.read(name, *v); },
                   [&](CameraSourceRef v) {
                       YAML::Node n;
                       if (!s.value_node(name, n)) return;
                       if (!n.IsScalar()) {
                           s.fail(n, s.key_path(name),
                                  "expected sim, file:PATH, an IPv4 address or a device id (got " + given(n) + ")");
                       }
                       set_camera_source(*v.camera, n.Scalar());
                   },
                   [&](vision::GrooveStyle* v) {
                       read_choice(s, name, *v, std::array<const char*, 2>{"engraved", "bevel"}, "engraved or bevel");
                   },
                   [&](LineOrder* v) {
                       read_choice(s, name, *v, std::array<const char*, 2>{"right", "left"}, "right or left");
                   },
                   [&](JobGroove* v) {
                       read_choice(s, name, *v, std::array<const char*, 3>{"auto", "engraved", "bevel"},
                                   "auto, engraved or bevel");
                   },
               },
               ref);
}

// One key of the table.
void read_key(Section& s, const ConfigSection& leaf, ServiceConfig& cfg) {
    read_value(s, leaf.name.c_str(), leaf.key->range, value_ref(*leaf.key, cfg));
}

// `jobs:` (after every key: a job starts as job 0 of what was read): a list of maps.
void read_jobs(Section& top, ServiceConfig& cfg, const std::string& origin) {
    YAML::Node list;
    if (!top.value_node("jobs", list) || list.IsNull()) return;
    if (!list.IsSequence()) top.fail(list, "jobs", "expected a list of jobs (got " + given(list) + ")");
    std::size_t i = 0;
    for (const auto& item : list) {
        const std::string at = "jobs[" + std::to_string(i++) + "]";
        if (!item.IsMap()) top.fail(item, at, "expected a map of job keys (got " + given(item) + ")");
        JobConfig job = job_zero(cfg);
        job.name.clear();  // a job must be named
        Section js(item, at, origin);
        for (const JobKey& k : job_keys()) {
            const std::string name(k.name);
            read_value(js, name.c_str(), k.range, k.member(job));
        }
        js.finish();
        cfg.jobs.push_back(std::move(job));
    }
}

// A section's keys and subsections in table order; unknown keys are then refused by finish().
void read_section(Section& s, const ConfigSection& section, ServiceConfig& cfg) {
    for (const ConfigSection& child : section.children) {
        if (child.key != nullptr) {
            read_key(s, child, cfg);
        } else {
            Section sub = s.section(child.name.c_str());
            read_section(sub, child, cfg);
            sub.finish();
        }
    }
}

// Sections at the top level as blocks, deeper ones (camera.roi) as one flow map.
void write_section(std::ostringstream& o, const ConfigSection& section, const ServiceConfig& cfg, int depth) {
    const std::string indent(depth > 0 ? 2 * static_cast<std::size_t>(depth) : 0, ' ');
    for (const ConfigSection& child : section.children) {
        if (child.key != nullptr) {
            o << indent << child.name << ": " << value_text(*child.key, cfg) << "\n";
        } else if (depth == 0) {
            o << child.name << ":\n";
            write_section(o, child, cfg, depth + 1);
        } else {
            o << indent << child.name << ": {";
            for (std::size_t i = 0; i < child.children.size(); ++i) {
                const ConfigSection& leaf = child.children[i];
                if (leaf.key == nullptr) throw std::logic_error(leaf.path + ": sections nest two levels at most");
                o << (i ? ", " : "") << leaf.name << ": " << value_text(*leaf.key, cfg);
            }
            o << "}\n";
        }
    }
}

}  // namespace

std::string to_string(const ListenAddress& address) { return address.host + ":" + std::to_string(address.port); }
std::string bind_host(const ListenAddress& address) {
    return address.host == "localhost" ? std::string("127.0.0.1") : address.host;
}

bool operator==(const ServiceConfig& a, const ServiceConfig& b) {
    const auto& ga = a.geometry;
    const auto& gb = b.geometry;
    const bool same_geometry = ga.focal_px == gb.focal_px && ga.cx == gb.cx && ga.cy == gb.cy &&
                               ga.height_mm == gb.height_mm && ga.pitch_deg == gb.pitch_deg && ga.width == gb.width &&
                               ga.height == gb.height && ga.k1 == gb.k1 && ga.k2 == gb.k2 && ga.p1 == gb.p1 &&
                               ga.p2 == gb.p2 && ga.k3 == gb.k3;
    return same_geometry && a.config_file == b.config_file && a.camera == b.camera && a.simulation == b.simulation &&
           a.engine == b.engine && a.modbus == b.modbus && a.http == b.http && a.recording == b.recording &&
           a.log_level == b.log_level && a.jobs == b.jobs;
}

ListenAddress parse_listen(const std::string& text, const std::string& key) {
    const auto fail = [&]() -> ListenAddress {
        throw ConfigError(key + ": expected HOST:PORT with HOST an IPv4 address or localhost and port 1..65535 "
                                "(0 = ephemeral) (got " + quote_value(text) + ")");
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
        read_section(top, config_tree(), cfg);
        read_jobs(top, cfg, origin);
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
    write_section(o, config_tree(), cfg, 0);
    o << "jobs: " << jobs_text(cfg) << "\n";
    return o.str();
}

std::string section_yaml(const ServiceConfig& cfg, std::string_view section) {
    for (const ConfigSection& child : config_tree().children) {
        if (child.key != nullptr || child.name != section) continue;
        std::ostringstream o;
        o << child.name << ":\n";
        write_section(o, child, cfg, 1);
        return o.str();
    }
    throw std::logic_error("no configuration section " + std::string(section));
}

}  // namespace seamtrack::service
