// seamtrackd's command line: --config FILE first, then the flags override it.
// The flags that set a key are the key table's (config_keys.cpp).
#include <CLI/CLI.hpp>

#include <algorithm>
#include <deque>
#include <iostream>
#include <stdexcept>
#include <string>
#include <variant>
#include <vector>

#include "service/config/config_detail.hpp"
#include "service/config/config_keys.hpp"
#include "service/config/service_config.hpp"

namespace seamtrack::service {

namespace {

// One flag of the table and where CLI11 stores its value (typed as the key, so
// CLI11 refuses "--fps fast" itself).
struct KeyFlag {
    std::string_view name;
    std::vector<const ConfigKey*> keys;  // in table order; the first that applies is set
    std::variant<double, int, std::string> value;
    CLI::Option* option = nullptr;
};

std::deque<KeyFlag> collect_flags() {
    std::deque<KeyFlag> flags;
    for (const ConfigKey& key : config_keys()) {
        if (key.flag.empty()) continue;
        auto it = std::find_if(flags.begin(), flags.end(), [&](const KeyFlag& f) { return f.name == key.flag; });
        if (it != flags.end()) {
            it->keys.push_back(&key);
            continue;
        }
        KeyFlag f;
        f.name = key.flag;
        f.keys.push_back(&key);
        ServiceConfig probe;
        const ValueRef ref = value_ref(key, probe);
        if (std::holds_alternative<double*>(ref)) {
            f.value = 0.0;
        } else if (std::holds_alternative<int*>(ref)) {
            f.value = 0;
        } else if (std::holds_alternative<std::string*>(ref) || std::holds_alternative<ListenAddress*>(ref) ||
                   std::holds_alternative<CameraSourceRef>(ref)) {
            f.value = std::string();
        } else {
            throw std::logic_error(std::string(key.path) + ": no command-line flag for a key of this type");
        }
        flags.push_back(std::move(f));
    }
    return flags;
}

const ConfigKey& help_key(const KeyFlag& f) { return *f.keys.front(); }

void add_flags(CLI::App& app, std::deque<KeyFlag>& flags) {
    std::vector<KeyFlag*> order;
    order.reserve(flags.size());
    for (KeyFlag& f : flags) order.push_back(&f);
    std::stable_sort(order.begin(), order.end(), [](const KeyFlag* a, const KeyFlag* b) {
        return help_key(*a).flag_position < help_key(*b).flag_position;
    });
    for (KeyFlag* f : order) {
        const ConfigKey& k = help_key(*f);
        const std::string name(f->name), help(k.flag_help);
        std::visit([&](auto& v) { f->option = app.add_option(name, v, help); }, f->value);
        f->option->type_name(std::string(k.flag_value));
    }
}

// Sets the key the flag names (the first whose flag_applies holds) from its value.
void apply_flag(const KeyFlag& f, ServiceConfig& cfg, config_detail::FlagOrigins& origins) {
    for (const ConfigKey* key : f.keys) {
        if (key->flag_applies != nullptr && !key->flag_applies(cfg)) continue;
        const ValueRef ref = value_ref(*key, cfg);
        if (auto* d = std::get_if<double*>(&ref)) {
            **d = std::get<double>(f.value);
        } else if (auto* i = std::get_if<int*>(&ref)) {
            **i = std::get<int>(f.value);
        } else if (auto* s = std::get_if<std::string*>(&ref)) {
            **s = std::get<std::string>(f.value);
        } else if (auto* l = std::get_if<ListenAddress*>(&ref)) {
            **l = parse_listen(std::get<std::string>(f.value), "command line: " + std::string(f.name));
        } else if (auto* c = std::get_if<CameraSourceRef>(&ref)) {
            set_camera_source(*c->camera, std::get<std::string>(f.value));
        }
        origins[std::string(key->path)] = std::string(f.name);
        return;
    }
}

}  // namespace

CommandLine interpret_command_line(int argc, const char* const* argv, std::string_view version) {
    CLI::App app{"seamtrackd: seam-tracking vision service (camera -> engine -> Modbus TCP offsets, HTTP metrics)",
                 "seamtrackd"};
    app.set_help_flag("-h,--help", "Print this help and exit");

    std::string config_file;
    bool print_config = false, show_version = false;

    auto* o_config = app.add_option("--config", config_file,
                                    "YAML configuration file (deploy/seamtrack.yaml documents every key); "
                                    "the flags below override it")
                         ->type_name("FILE");
    std::deque<KeyFlag> flags = collect_flags();
    add_flags(app, flags);
    app.add_flag("--print-config", print_config, "Print the effective configuration as YAML and exit");
    app.add_flag("--version", show_version, "Print the version and exit");

    CommandLine result;
    try {
        app.parse(argc, argv);
    } catch (const CLI::CallForHelp&) {
        result.action = CommandLineAction::kHelp;
        result.output = app.help();
        return result;
    } catch (const CLI::CallForAllHelp&) {
        result.action = CommandLineAction::kHelp;
        result.output = app.help("", CLI::AppFormatMode::All);
        return result;
    } catch (const CLI::ParseError& e) {
        throw ConfigError(std::string("command line: ") + e.what() + " (seamtrackd --help lists the flags)");
    }

    if (show_version) {
        result.action = CommandLineAction::kVersion;
        result.output = "seamtrackd " + std::string(version) + "\n";
        return result;
    }

    ServiceConfig cfg;
    if (o_config->count() > 0) cfg = load_config_file(config_file);

    // In table order: --camera before --fps, whose key depends on the camera kind.
    config_detail::FlagOrigins origins;
    for (const KeyFlag& f : flags) {
        if (f.option->count() > 0) apply_flag(f, cfg, origins);
    }
    config_detail::validate_with_origins(cfg, origins);

    result.config = std::move(cfg);
    if (print_config) {
        result.action = CommandLineAction::kPrintConfig;
        result.output = to_yaml(result.config);
    }
    return result;
}

std::optional<ServiceConfig> parse_command_line(int argc, const char* const* argv, std::string_view version) {
    CommandLine cl = interpret_command_line(argc, argv, version);
    if (cl.action != CommandLineAction::kRun) {
        std::cout << cl.output << std::flush;
        return std::nullopt;
    }
    return std::move(cl.config);
}

}  // namespace seamtrack::service
