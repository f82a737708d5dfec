// A command line run to completion through /bin/sh, as a user would type it: stdin
// from /dev/null, stdout and stderr captured apart (neither is a terminal, so the
// tools print no progress), its exit status and wall time.
#pragma once

#include <sys/wait.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "tests/support/temp_dir.hpp"

namespace seamtrack::test {

// `s` as one word for /bin/sh, in single quotes.
inline std::string shell_quote(const std::string& s) {
    std::string out = "'";
    for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
    return out + "'";
}

struct CommandResult {
    int status = -1;  // exit code; -1 when it did not exit normally (a signal, a timeout's kill)
    std::string out, err;
    double seconds = 0;
};

// Runs `cmd`, its output kept in files under `dir` (which must exist).
inline CommandResult run_command(const std::string& cmd, const std::filesystem::path& dir) {
    const std::filesystem::path o = dir / "stdout", e = dir / "stderr";
    const std::string full = cmd + " >" + shell_quote(o.string()) + " 2>" + shell_quote(e.string()) + " </dev/null";
    const auto t0 = std::chrono::steady_clock::now();
    const int rc = std::system(full.c_str());
    CommandResult r;
    r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    r.status = (rc != -1 && WIFEXITED(rc)) ? WEXITSTATUS(rc) : -1;
    r.out = slurp(o);
    r.err = slurp(e);
    return r;
}

}  // namespace seamtrack::test
