// The fuzz targets in every build (gcc release / asan / tsan included, where
// libFuzzer is not available): each tests/fuzz/fuzz_*.cpp is compiled a second
// time with its entry function renamed (-DLLVMFuzzerTestOneInput=<target>_one,
// see CMakeLists.txt) and driven from here:
//   Targets/FuzzReplay.Corpus/<target>  every committed seed in corpus/<target>/ once;
//   Targets/FuzzReplay.Random/<target>  a bounded, deterministic random test: a fixed-seed
//       mutator (bit flips, byte edits, inserts/deletes, dictionary tokens,
//       splices of seeds) makes SEAMTRACK_FUZZ_REPLAY_RUNS inputs (default 5000)
//       or stops after SEAMTRACK_FUZZ_REPLAY_SECONDS (default 3), whichever first;
//   FuzzReplayFile.File         replays SEAMTRACK_FUZZ_FILE through
//       SEAMTRACK_FUZZ_TARGET (skipped unless both are set): reproduces a crash
//       artifact without clang.
// A finding aborts inside the target (or throws): the input is saved as
// fuzz-replay-<target>-<n>.bin in the working directory and its name printed,
// so it can be replayed with FuzzReplay.File or build-fuzz/bin/<target>.
#include <cxxabi.h>
#include <gtest/gtest.h>

#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <ostream>
#include <random>
#include <string>
#include <typeinfo>
#include <vector>

namespace fs = std::filesystem;

#define SEAMTRACK_FUZZ_TARGET(name, max_len) extern "C" int name##_one(const std::uint8_t*, std::size_t);
#include "fuzz_replay_targets.inc"  // fuzz_targets.def, as configured (CMakeLists.txt)
#undef SEAMTRACK_FUZZ_TARGET

// Present when linked with a sanitizer runtime (ASan/TSan/UBSan): runs before
// the process dies of a sanitizer report.
extern "C" void __sanitizer_set_death_callback(void (*callback)(void)) __attribute__((weak));

namespace {

using Bytes = std::vector<std::uint8_t>;
using Entry = int (*)(const std::uint8_t*, std::size_t);

struct Target {
    const char* name;
    std::size_t max_len;
    Entry entry;
};

// gtest prints the parameter into the test list (and CTest's test names).
[[maybe_unused]] void PrintTo(const Target& t, std::ostream* os) { *os << t.name; }

const Target kTargets[] = {
#define SEAMTRACK_FUZZ_TARGET(name, max_len) {#name, max_len, &name##_one},
#include "fuzz_replay_targets.inc"  // fuzz_targets.def, as configured (CMakeLists.txt)
#undef SEAMTRACK_FUZZ_TARGET
};

const fs::path kFuzzDir = fs::path(SEAMTRACK_SOURCE_DIR) / "tests" / "fuzz";

Bytes read_file(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    return Bytes(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

std::vector<std::pair<fs::path, Bytes>> corpus(const std::string& target) {
    std::vector<std::pair<fs::path, Bytes>> out;
    const fs::path dir = kFuzzDir / "corpus" / target;
    if (!fs::is_directory(dir)) return out;
    for (const auto& e : fs::directory_iterator(dir))
        if (e.is_regular_file()) out.emplace_back(e.path(), read_file(e.path()));
    std::sort(out.begin(), out.end());
    return out;
}

// libFuzzer dictionary format: one "token" per line (optionally name="token"),
// escapes \\ \" \xNN, # comments.
std::vector<Bytes> dictionary(const std::string& target) {
    std::vector<Bytes> out;
    std::ifstream in(kFuzzDir / "dict" / (target + ".dict"));
    std::string line;
    while (std::getline(in, line)) {
        const auto q = line.find('"');
        const auto e = line.rfind('"');
        if (line.empty() || line[0] == '#' || q == std::string::npos || e <= q) continue;
        Bytes tok;
        for (std::size_t i = q + 1; i < e; ++i) {
            if (line[i] == '\\' && i + 1 < e) {
                if (line[i + 1] == 'x' && i + 3 < e) {
                    tok.push_back(static_cast<std::uint8_t>(std::stoi(line.substr(i + 2, 2), nullptr, 16)));
                    i += 3;
                } else {
                    tok.push_back(static_cast<std::uint8_t>(line[++i]));
                }
            } else {
                tok.push_back(static_cast<std::uint8_t>(line[i]));
            }
        }
        if (!tok.empty()) out.push_back(std::move(tok));
    }
    return out;
}

// --- the input being run, for the crash report --------------------------------

struct Current {
    const std::uint8_t* data = nullptr;
    std::size_t size = 0;
    char path[4096] = {};     // where to save it
    char label[512] = {};     // what it is (seed file, random input #n)
} g_current;

void write_all(int fd, const void* p, std::size_t n) {
    const auto* c = static_cast<const char*>(p);
    while (n > 0) {
        const ssize_t w = ::write(fd, c, n);
        if (w <= 0) return;
        c += w;
        n -= static_cast<std::size_t>(w);
    }
}

void say(const char* s) { write_all(2, s, std::strlen(s)); }

// Async-signal-safe: open/write/close only.
void save_current() {
    if (!g_current.data && g_current.size != 0) return;
    if (g_current.path[0] == '\0') return;
    const int fd = ::open(g_current.path, O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd < 0) return;
    write_all(fd, g_current.data, g_current.size);
    ::close(fd);
    say("\nFUZZ REPLAY: finding on ");
    say(g_current.label);
    say("\nFUZZ REPLAY: input saved as ");
    say(g_current.path);
    say("\n");
    g_current.path[0] = '\0';
}

extern "C" void on_fatal_signal(int sig) {
    save_current();
    ::signal(sig, SIG_DFL);
    ::raise(sig);
}

void install_crash_handlers() {
    static bool done = false;
    if (done) return;
    done = true;
    for (int sig : {SIGABRT, SIGSEGV, SIGBUS, SIGILL, SIGFPE, SIGTRAP}) {
        struct sigaction sa {};
        sa.sa_handler = on_fatal_signal;
        sigemptyset(&sa.sa_mask);
        sa.sa_flags = SA_NODEFER | SA_RESETHAND;
        // Keep a sanitizer's own SEGV handler (it prints the report, then calls the death callback).
        struct sigaction old {};
        ::sigaction(sig, nullptr, &old);
        if (sig != SIGABRT && old.sa_handler != SIG_DFL && old.sa_handler != SIG_IGN) continue;
        ::sigaction(sig, &sa, nullptr);
    }
    if (__sanitizer_set_death_callback) __sanitizer_set_death_callback(save_current);
}

std::string type_name(const std::exception& e) {
    int status = 0;
    char* d = abi::__cxa_demangle(typeid(e).name(), nullptr, nullptr, &status);
    std::string out = (status == 0 && d) ? d : typeid(e).name();
    std::free(d);
    return out;
}

// Runs one input; a finding ends the process (abort) or throws (reported here).
::testing::AssertionResult run_one(const Target& t, const Bytes& input, const std::string& label) {
    static int saved = 0;
    static const fs::path cwd = fs::current_path();
    const std::string path = (cwd / ("fuzz-replay-" + std::string(t.name) + "-" + std::to_string(saved) + ".bin")).string();
    std::snprintf(g_current.path, sizeof g_current.path, "%s", path.c_str());
    std::snprintf(g_current.label, sizeof g_current.label, "%s: %s", t.name, label.c_str());
    g_current.data = input.data();
    g_current.size = input.size();
    try {
        t.entry(input.data(), input.size());
    } catch (const std::exception& e) {
        save_current();
        ++saved;
        return ::testing::AssertionFailure() << t.name << " let a " << type_name(e) << " escape (\"" << e.what()
                                             << "\") on " << label << "; input saved as " << path;
    } catch (...) {
        save_current();
        ++saved;
        return ::testing::AssertionFailure() << t.name << " let a non-std exception escape on " << label
                                             << "; input saved as " << path;
    }
    g_current.path[0] = '\0';
    g_current.data = nullptr;
    g_current.size = 0;
    return ::testing::AssertionSuccess();
}

// --- the deterministic mutator ------------------------------------------------

class Mutator {
public:
    Mutator(std::uint64_t seed, std::vector<Bytes> seeds, std::vector<Bytes> dict, std::size_t max_len)
        : rng_(seed), seeds_(std::move(seeds)), dict_(std::move(dict)), max_len_(max_len) {
        if (seeds_.empty()) seeds_.emplace_back();
        pool_ = seeds_;
    }

    Bytes next() {
        Bytes b = pool_[pick(pool_.size())];
        // Mostly one or two edits (a seed's near neighbours), sometimes many.
        const std::size_t r = pick(8);
        const int n = r < 4 ? 1 : r < 7 ? 2 + static_cast<int>(pick(3)) : 5 + static_cast<int>(pick(12));
        for (int i = 0; i < n; ++i) mutate(b);
        if (b.size() > max_len_) b.resize(max_len_);
        // Keep some mutants as bases for later ones (stacked mutations), bounded.
        if (pick(8) == 0) {
            if (pool_.size() < 512) pool_.push_back(b);
            else pool_[seeds_.size() + pick(pool_.size() - seeds_.size())] = b;
        }
        return b;
    }

private:
    std::size_t pick(std::size_t n) { return n == 0 ? 0 : static_cast<std::size_t>(rng_() % n); }

    void mutate(Bytes& b) {
        static const std::uint8_t kInteresting[] = {0,   1,   2,   0x7f, 0x80, 0xff, '\n', '\r', ',',  ':', '"',
                                                    '\'', '{', '}', '[',  ']',  '-',  '.',  ' ',  '\t', '#', '&',
                                                    '*', '!', '|', '>',  '\\', 'e',  '0',  '9',  6,    16};
        const std::size_t op = pick(11);
        if (b.empty() && op < 6) {
            b.push_back(static_cast<std::uint8_t>(rng_()));
            return;
        }
        switch (op) {
            case 0: b[pick(b.size())] ^= static_cast<std::uint8_t>(1u << pick(8)); break;
            case 1: b[pick(b.size())] = static_cast<std::uint8_t>(rng_()); break;
            case 2: b[pick(b.size())] = kInteresting[pick(sizeof kInteresting)]; break;
            case 3: {  // delete a range
                const std::size_t at = pick(b.size());
                const std::size_t n = 1 + pick(std::min<std::size_t>(b.size() - at, pick(4) == 0 ? 64 : 4));
                b.erase(b.begin() + static_cast<std::ptrdiff_t>(at), b.begin() + static_cast<std::ptrdiff_t>(at + n));
                break;
            }
            case 4: {  // duplicate a range
                const std::size_t at = pick(b.size());
                const std::size_t n = 1 + pick(std::min<std::size_t>(b.size() - at, 32));
                const Bytes chunk(b.begin() + static_cast<std::ptrdiff_t>(at),
                                  b.begin() + static_cast<std::ptrdiff_t>(at + n));
                b.insert(b.begin() + static_cast<std::ptrdiff_t>(pick(b.size() + 1)), chunk.begin(), chunk.end());
                break;
            }
            case 5: {  // arithmetic on a byte
                auto& c = b[pick(b.size())];
                c = static_cast<std::uint8_t>(c + static_cast<int>(pick(35)) - 17);
                break;
            }
            case 6: {  // insert random bytes
                const std::size_t n = 1 + pick(8);
                const auto at = b.begin() + static_cast<std::ptrdiff_t>(pick(b.size() + 1));
                Bytes chunk(n);
                for (auto& c : chunk) c = pick(2) ? static_cast<std::uint8_t>(rng_()) : kInteresting[pick(sizeof kInteresting)];
                b.insert(at, chunk.begin(), chunk.end());
                break;
            }
            case 7:
            case 8: {  // insert or overwrite with a dictionary token
                if (dict_.empty()) break;
                const Bytes& tok = dict_[pick(dict_.size())];
                const std::size_t at = pick(b.size() + 1);
                if (op == 7 || at + tok.size() > b.size()) {
                    b.insert(b.begin() + static_cast<std::ptrdiff_t>(at), tok.begin(), tok.end());
                } else {
                    std::copy(tok.begin(), tok.end(), b.begin() + static_cast<std::ptrdiff_t>(at));
                }
                break;
            }
            case 9: {  // splice: our prefix + another seed's suffix
                const Bytes& o = seeds_[pick(seeds_.size())];
                const std::size_t cut = pick(b.size() + 1);
                const std::size_t from = pick(o.size() + 1);
                b.resize(cut);
                b.insert(b.end(), o.begin() + static_cast<std::ptrdiff_t>(from), o.end());
                break;
            }
            default: {  // insert a piece of another seed
                const Bytes& o = seeds_[pick(seeds_.size())];
                if (o.empty()) break;
                const std::size_t from = pick(o.size());
                const std::size_t n = 1 + pick(std::min<std::size_t>(o.size() - from, 128));
                b.insert(b.begin() + static_cast<std::ptrdiff_t>(pick(b.size() + 1)),
                         o.begin() + static_cast<std::ptrdiff_t>(from), o.begin() + static_cast<std::ptrdiff_t>(from + n));
                break;
            }
        }
    }

    std::mt19937_64 rng_;
    std::vector<Bytes> seeds_;
    std::vector<Bytes> pool_;
    std::vector<Bytes> dict_;
    std::size_t max_len_;
};

long env_number(const char* name, long fallback) {
    const char* v = std::getenv(name);
    if (!v || !*v) return fallback;
    char* end = nullptr;
    const long n = std::strtol(v, &end, 10);
    return (end && *end == '\0' && n >= 0) ? n : fallback;
}

std::uint64_t fnv1a(const char* s) {
    std::uint64_t h = 1469598103934665603ull;
    for (; *s; ++s) h = (h ^ static_cast<unsigned char>(*s)) * 1099511628211ull;
    return h;
}

class FuzzReplay : public ::testing::TestWithParam<Target> {
protected:
    void SetUp() override { install_crash_handlers(); }
};

TEST_P(FuzzReplay, Corpus) {
    const Target& t = GetParam();
    const auto seeds = corpus(t.name);
    ASSERT_FALSE(seeds.empty()) << "no seeds in " << (kFuzzDir / "corpus" / t.name);
    for (const auto& [path, bytes] : seeds) {
        EXPECT_LE(bytes.size(), t.max_len) << path << " is longer than the target's max_len (fuzz_targets.def)";
        ASSERT_TRUE(run_one(t, bytes, "seed " + path.string()));
    }
    std::printf("%s: %zu seeds replayed\n", t.name, seeds.size());
}

TEST_P(FuzzReplay, Random) {
    const Target& t = GetParam();
    std::vector<Bytes> seeds;
    for (auto& [path, bytes] : corpus(t.name)) seeds.push_back(std::move(bytes));
    Mutator mutator(fnv1a(t.name), std::move(seeds), dictionary(t.name), t.max_len);
    const long runs = env_number("SEAMTRACK_FUZZ_REPLAY_RUNS", 5000);
    const auto cap = std::chrono::seconds(env_number("SEAMTRACK_FUZZ_REPLAY_SECONDS", 3));
    const auto start = std::chrono::steady_clock::now();
    long done = 0;
    for (; done < runs; ++done) {
        if ((done & 63) == 0 && std::chrono::steady_clock::now() - start > cap) break;
        const Bytes input = mutator.next();
        ASSERT_TRUE(run_one(t, input, "random input #" + std::to_string(done) + " (seed fnv1a(name))"));
    }
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::printf("%s: %ld random inputs in %.2f s%s\n", t.name, done, s, done < runs ? " (time cap)" : "");
    EXPECT_GT(done, 0);
}

std::string target_name(const ::testing::TestParamInfo<Target>& info) { return info.param.name; }

INSTANTIATE_TEST_SUITE_P(Targets, FuzzReplay, ::testing::ValuesIn(kTargets), target_name);

TEST(FuzzReplayFile, File) {
    const char* file = std::getenv("SEAMTRACK_FUZZ_FILE");
    const char* name = std::getenv("SEAMTRACK_FUZZ_TARGET");
    if (!file || !name)
        GTEST_SKIP() << "manual replay of one input, opt-in: set SEAMTRACK_FUZZ_FILE=<input> and "
                        "SEAMTRACK_FUZZ_TARGET=<fuzz target>";
    install_crash_handlers();
    const auto it = std::find_if(std::begin(kTargets), std::end(kTargets),
                                 [&](const Target& t) { return std::strcmp(t.name, name) == 0; });
    ASSERT_NE(it, std::end(kTargets)) << "unknown fuzz target " << name;
    ASSERT_TRUE(fs::is_regular_file(file)) << file;
    EXPECT_TRUE(run_one(*it, read_file(file), std::string("file ") + file));
}

}  // namespace
