// Shared by the fuzz targets (tests/fuzz/fuzz_*.cpp): how a target reports a
// finding. Everything here has internal linkage, so each target still defines
// nothing global but its entry function.
//
// A finding prints "FUZZ FINDING: <what>" (plus the offending text, escaped and
// cut to a few hundred bytes) on stderr and aborts: libFuzzer turns the abort
// into a crash-* artifact, the gcc replay test (fuzz_replay_test.cpp) into a
// failed test that saves the input. An exception a target lets escape is a
// finding the same way (std::terminate -> abort).
#pragma once

#include <cstdio>
#include <cstdlib>
#include <optional>
#include <string>
#include <string_view>

namespace {

// Printable, one line, at most `limit` input bytes.
[[maybe_unused]] std::string fuzz_escape(std::string_view s, std::size_t limit = 400) {
    std::string out;
    for (std::size_t i = 0; i < s.size() && i < limit; ++i) {
        const auto c = static_cast<unsigned char>(s[i]);
        if (c == '\\') {
            out += "\\\\";
        } else if (c == '\n') {
            out += "\\n";
        } else if (c >= 0x20 && c < 0x7f) {
            out += static_cast<char>(c);
        } else {
            static constexpr char kHex[] = "0123456789abcdef";
            out += "\\x";
            out += kHex[c >> 4];
            out += kHex[c & 15];
        }
    }
    if (s.size() > limit) out += "...(" + std::to_string(s.size()) + " bytes)";
    return out;
}

[[noreturn, maybe_unused]] void fuzz_finding(const char* what, std::string_view detail1 = {},
                                             std::string_view detail2 = {}) {
    std::fprintf(stderr, "FUZZ FINDING: %s\n", what);
    if (!detail1.empty()) std::fprintf(stderr, "  | %s\n", fuzz_escape(detail1).c_str());
    if (!detail2.empty()) std::fprintf(stderr, "  | %s\n", fuzz_escape(detail2).c_str());
    std::fflush(stderr);
    std::abort();
}

[[maybe_unused]] bool fuzz_starts_with(std::string_view s, std::string_view prefix) {
    return s.substr(0, prefix.size()) == prefix;
}

}  // namespace

// FUZZ_CHECK(condition, "what is wrong"[, detail[, detail]]): a finding unless condition holds.
#define FUZZ_CHECK(cond, ...)                                      \
    do {                                                           \
        if (!(cond)) fuzz_finding("(" #cond ") " __VA_ARGS__);     \
    } while (0)

namespace {

// A refused file's error (dataset/ DatasetError): "<file>: ...", on one line.
[[maybe_unused]] void fuzz_check_file_error(const std::string& msg, const std::string& file) {
    FUZZ_CHECK(fuzz_starts_with(msg, file + ": "), "DatasetError must name the file", msg);
    FUZZ_CHECK(msg.find_first_of("\r\n") == std::string::npos, "DatasetError must be one line", msg);
}

// What a dataset reader, read(text, file), made of the input; nullopt when it refused
// it with an Error (DatasetError) whose message passes fuzz_check_file_error().
template <class Error, class Read>
auto fuzz_read_dataset(Read read, const std::string& text, const std::string& file)
    -> std::optional<decltype(read(text, file))> {
    try {
        return read(text, file);
    } catch (const Error& e) {
        fuzz_check_file_error(e.what(), file);
        return std::nullopt;
    }
}

}  // namespace
