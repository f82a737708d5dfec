// A folder as one uncompressed POSIX ustar archive in memory (GET
// /recordings/NAME.tar). Written by hand: libarchive is not among the
// project's Debian dependencies (../shared/design/dependencies.md), and a
// recording is a handful of regular files in two levels, which ustar covers.
#pragma once

#include <filesystem>
#include <string>

namespace seamtrack::service {

// The regular files under `dir` (sorted, sub-folders included) as `top/<relative path>`
// members, with their folders; false with `err` naming the file on a read error or a
// path longer than ustar allows (100 bytes of name + 155 of prefix).
bool tar_folder(const std::filesystem::path& dir, const std::string& top, std::string& out, std::string& err);

}  // namespace seamtrack::service
