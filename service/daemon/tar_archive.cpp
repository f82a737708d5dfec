#include "service/daemon/tar_archive.hpp"

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <string_view>
#include <vector>

namespace seamtrack::service {

namespace fs = std::filesystem;

namespace {

// Text into a fixed-width header field (NUL padding is already there; no terminator needed).
void put(char* field, std::string_view v) { std::copy(v.begin(), v.end(), field); }

void octal(char* field, std::size_t width, unsigned long long v) {
    std::snprintf(field, width, "%0*llo", static_cast<int>(width - 1), v);
}

// One 512-byte header; false when the name does not fit.
bool header(std::string& out, const std::string& name, unsigned long long size, bool directory) {
    char h[512];
    std::memset(h, 0, sizeof h);
    std::string prefix, base = name;
    if (base.size() > 100) {
        // Split at a '/' so that the prefix has at most 155 bytes and the name at most 100.
        const std::size_t cut = name.rfind('/', 155);
        if (cut == std::string::npos || name.size() - cut - 1 > 100 || cut == 0) return false;
        prefix = name.substr(0, cut);
        base = name.substr(cut + 1);
    }
    put(h, base);
    octal(h + 100, 8, directory ? 0755 : 0644);
    octal(h + 108, 8, 0);
    octal(h + 116, 8, 0);
    octal(h + 124, 12, size);
    octal(h + 136, 12, 0);
    h[156] = directory ? '5' : '0';
    put(h + 257, std::string_view("ustar\0", 6));
    put(h + 263, "00");
    put(h + 265, "seamtrack");
    put(h + 297, "seamtrack");
    put(h + 345, prefix);
    std::memset(h + 148, ' ', 8);
    unsigned sum = 0;
    for (unsigned char c : h) sum += c;
    std::snprintf(h + 148, 8, "%06o", sum);  // six digits, NUL, then the space already there
    h[155] = ' ';
    out.append(h, sizeof h);
    return true;
}

}  // namespace

bool tar_folder(const fs::path& dir, const std::string& top, std::string& out, std::string& err) {
    std::vector<fs::path> entries;
    std::error_code ec;
    for (fs::recursive_directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec))
        entries.push_back(it->path());
    if (ec) {
        err = "cannot list " + dir.string() + ": " + ec.message();
        return false;
    }
    std::sort(entries.begin(), entries.end());
    if (!header(out, top + "/", 0, true)) {
        err = "name too long: " + top;
        return false;
    }
    for (const fs::path& p : entries) {
        const std::string name = top + "/" + p.lexically_relative(dir).generic_string();
        if (fs::is_directory(p, ec)) {
            if (!header(out, name + "/", 0, true)) {
                err = "name too long for tar: " + name;
                return false;
            }
            continue;
        }
        if (!fs::is_regular_file(p, ec)) continue;
        std::ifstream in(p, std::ios::binary);
        std::string data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
        if (!in.good() && !in.eof()) {
            err = "cannot read " + p.string();
            return false;
        }
        if (!header(out, name, data.size(), false)) {
            err = "name too long for tar: " + name;
            return false;
        }
        out += data;
        out.append((512 - data.size() % 512) % 512, '\0');
    }
    out.append(1024, '\0');  // two zero blocks end the archive
    return true;
}

}  // namespace seamtrack::service
