// Recordings in the dataset format end to end, on 127.0.0.1 with the file
// camera (no GigE): POST /record?seconds=2 on a running seamtrackd, the
// recording listed by GET /recordings and downloaded as one tar; `seamtrack
// eval REC` and `seamtrackd --camera file:REC` both reproduce its results.csv
// (same modes, offsets within 1 µm); a POST from an address outside the
// allow-list is refused; a disk that fills up during a recording costs the
// recording (counted, alarmed, nothing half-written left), never steering.
#include <gtest/gtest.h>

#include <cstdio>

#include <nlohmann/json.hpp>

#include "daemon_test_support.hpp"
#include "dataset/dataset.hpp"
#include "dataset/recording.hpp"

using namespace seamtrack;
using namespace seamtrack::test;
namespace reg = protocol::reg;
namespace sb = protocol::status_bit;

namespace {

const std::string kDataset = source_dir() + "/tests/data/datasets/d1_straight_rust";

std::string file_camera_yaml(const std::string& source, double fps, bool loop) {
    return "camera: {source: \"file:" + source + "\", frame_rate_hz: " + std::to_string(fps) +
           ", loop: " + (loop ? "true" : "false") + "}\n";
}

std::optional<http::ParsedResponse> post(std::uint16_t port, const std::string& target) {
    return http::fetch(port, target, "POST");
}

// stdout of a shell command (bounded by the command itself).
std::string run(const std::string& cmd, int& status) {
    std::string out;
    FILE* p = ::popen(cmd.c_str(), "r");
    if (!p) {
        status = -1;
        return out;
    }
    char buf[4096];
    for (std::size_t n; (n = std::fread(buf, 1, sizeof buf, p)) > 0;) out.append(buf, n);
    status = ::pclose(p);
    return out;
}

// Waits (bounded) until GET /recordings lists `name` and nothing is being recorded.
bool wait_listed(std::uint16_t port, const std::string& name, std::chrono::milliseconds timeout) {
    return wait_for(
        [&] {
            const auto r = http::fetch(port, "/recordings");
            if (!r || r->status != 200) return false;
            const auto j = nlohmann::json::parse(r->body, nullptr, false);
            if (j.is_discarded() || j["active"].get<bool>()) return false;
            for (const auto& e : j["recordings"])
                if (e["name"] == name) return true;
            return false;
        },
        timeout, 100ms);
}

// Frame by frame: the same modes, pair found, engine ids, and offsets within 1 µm.
void expect_same_results(const std::vector<eval::RecordedResult>& a, const std::vector<eval::RecordedResult>& b,
                         const std::string& what) {
    ASSERT_EQ(a.size(), b.size()) << what;
    double max_um = 0;
    for (std::size_t i = 0; i < a.size(); ++i) {
        ASSERT_EQ(a[i].mode, b[i].mode) << what << " frame " << i;
        ASSERT_EQ(a[i].found, b[i].found) << what << " frame " << i;
        ASSERT_EQ(a[i].engine_frame_id, b[i].engine_frame_id) << what << " frame " << i;
        if (!a[i].found) continue;
        for (std::size_t line = 0; line < 2; ++line)
            max_um = std::max(max_um, std::abs(a[i].offset_mm[line] - b[i].offset_mm[line]) * 1000.0);
    }
    EXPECT_LE(max_um, 1.0) << what;
    std::printf("%s: %zu frames, modes equal, max offset difference %.6f um\n", what.c_str(), a.size(), max_um);
}

}  // namespace

TEST(SeamtrackdSequenceRecording, PostRecordThenEvalAndFileReplayReproduceItAndItDownloads) {
    ASSERT_TRUE(fs::exists(kDataset + "/meta.json")) << "sample dataset missing: " << kDataset;
    const std::string recs = temp_dir("seqrec-recs");
    Daemon d("seqrec", file_camera_yaml(kDataset, 25, true) +
                           "http: {allow_write: true, write_min_interval_ms: 1000}\n"
                           "recording: {sequences_dir: \"" + recs + "\", pretrigger_s: 1}\n");
    MockPlc plc(d.modbus_port);
    ASSERT_NO_FATAL_FAILURE(wait_valid_result(d, plc));
    // A second of frames in the pre-trigger ring.
    ASSERT_TRUE(wait_for([&] {
        const auto s = fetch_status(d.http_port);
        return s && (*s)["recordings"]["ring_seconds"].get<double>() >= 0.9;
    }, 10s, 50ms)) << d.proc.log();

    const auto r = post(d.http_port, "/record?seconds=2");
    ASSERT_TRUE(r.has_value());
    ASSERT_EQ(r->status, 202) << r->body;
    const std::string name = nlohmann::json::parse(r->body)["name"].get<std::string>();
    const auto again = post(d.http_port, "/record?seconds=2");  // within write_min_interval_ms
    ASSERT_TRUE(again.has_value());
    EXPECT_EQ(again->status, 429) << again->body;
    ASSERT_TRUE(wait_listed(d.http_port, name, 15s)) << d.proc.log();

    const fs::path rec = fs::path(recs) / name;
    const eval::DatasetMeta meta = eval::load_meta(rec);
    const std::vector<eval::RecordedResult> recorded = eval::load_results(rec, meta);
    // ~1 s before (25 frames/s) and 2 s after the trigger; a sanitizer build's engine is too slow
    // for 25 frames/s (the hand-off drops what it cannot process, and so does the recording).
    EXPECT_GE(meta.frames, kSanitizerBuild ? 10 : 60);
    std::ifstream meta_in(rec / "meta.json");
    const auto meta_json = nlohmann::json::parse(meta_in);
    EXPECT_GT(meta_json["recording"]["pretrigger_frames"].get<int>(), 0) << "the ring's frames are in it";
    EXPECT_TRUE(fs::is_regular_file(rec / "engine_state.json"));
    int valid = 0;
    for (const auto& x : recorded) valid += x.valid ? 1 : 0;
    EXPECT_GT(valid, meta.frames / 2);

    // seamtrack eval REC: no truth, compared with results.csv.
    int status = 0;
    const std::string out =
        run(shell_quote(bin_dir() + "/seamtrack") + " eval " + shell_quote(rec.string()) + " --no-predictions --quiet",
            status);
    std::printf("seamtrack eval %s: %s", name.c_str(), out.c_str());
    ASSERT_EQ(WEXITSTATUS(status), 0) << out;
    const auto j = nlohmann::json::parse(out);
    EXPECT_TRUE(j["reproduced"].get<bool>());
    EXPECT_EQ(j["frames"].get<int>(), meta.frames);
    EXPECT_EQ(j["mode_matches"].get<int>(), meta.frames);
    EXPECT_LE(j["max_offset_diff_um"].get<double>(), 1.0);
    EXPECT_EQ(j["start_state"].get<std::string>(), "restored");

    // The archive: one tar holding the whole folder, which evaluates the same.
    http::Conn c(d.http_port);
    ASSERT_TRUE(c.send(http::get_request("/recordings/" + name + ".tar", "GET", true)));
    const auto tar = c.read_response(false, 20s);
    ASSERT_TRUE(tar.has_value());
    ASSERT_EQ(tar->status, 200);
    EXPECT_EQ(tar->header("content-type"), "application/x-tar");
    const std::string unpack = temp_dir("seqrec-unpack");
    std::ofstream(unpack + "/r.tar", std::ios::binary) << tar->body;
    ASSERT_EQ(std::system(("tar -xf " + shell_quote(unpack + "/r.tar") + " -C " + shell_quote(unpack)).c_str()), 0);
    const std::string copy = unpack + "/" + name;
    run(shell_quote(bin_dir() + "/seamtrack") + " eval " + shell_quote(copy) + " --no-predictions --quiet", status);
    EXPECT_EQ(WEXITSTATUS(status), 0) << "the downloaded copy does not replay";
    EXPECT_EQ(d.get("/recordings/rec-nope.tar")->status, 404);
    EXPECT_EQ(d.get("/recordings/..%2f" + name + ".tar")->status, 404);
    const auto st = d.proc.stop(SIGTERM, 10s);
    ASSERT_TRUE(st);
    EXPECT_EQ(WEXITSTATUS(*st), 0) << d.proc.log();

    // seamtrackd --camera file:REC: the replayed frames, recorded again once the source has
    // played them all (the ring holds them), give the same results.
    const std::string recs2 = temp_dir("seqrec-replay-recs");
    Daemon replay("seqrec-replay", file_camera_yaml(rec.string(), 10, false) +
                                       "http: {allow_write: true}\n"
                                       "recording: {sequences_dir: \"" + recs2 + "\", pretrigger_s: 60}\n");
    ASSERT_TRUE(replay.wait_http(20s)) << replay.proc.log();
    ASSERT_TRUE(wait_for([&] {
        const auto s = fetch_status(replay.http_port);
        return s && (*s)["camera"]["state"] == "finished";
    }, 30s, 100ms)) << replay.proc.log();
    const auto r2 = post(replay.http_port, "/record?seconds=0.1");
    ASSERT_TRUE(r2.has_value());
    ASSERT_EQ(r2->status, 202) << r2->body;
    const std::string name2 = nlohmann::json::parse(r2->body)["name"].get<std::string>();
    ASSERT_TRUE(wait_listed(replay.http_port, name2, 15s)) << replay.proc.log();
    const fs::path rec2 = fs::path(recs2) / name2;
    const auto replayed = eval::load_results(rec2, eval::load_meta(rec2));
    expect_same_results(recorded, replayed, "seamtrackd --camera file:REC");
    EXPECT_NE(replay.proc.log().find("engine settings from meta.json"), std::string::npos);
    const auto st2 = replay.proc.stop(SIGTERM, 10s);
    ASSERT_TRUE(st2);
    EXPECT_EQ(WEXITSTATUS(*st2), 0) << replay.proc.log();
}

TEST(SeamtrackdSequenceRecording, PostFromAnAddressNotAllowedIsRefused) {
    const std::string recs = temp_dir("seqrec-refused-recs");
    Daemon d("seqrec-refused", file_camera_yaml(kDataset, 25, true) +
                                   "http: {allow_write: true, write_allowed_clients: [\"10.9.9.9\"]}\n"
                                   "recording: {sequences_dir: \"" + recs + "\"}\n");
    ASSERT_TRUE(d.wait_http(20s)) << d.proc.log();
    const auto r = post(d.http_port, "/record?seconds=1");
    ASSERT_TRUE(r.has_value());
    EXPECT_EQ(r->status, 403) << r->body;
    EXPECT_NE(r->body.find("write_allowed_clients"), std::string::npos) << r->body;
    EXPECT_EQ(d.get("/record?seconds=1")->status, 405);  // GET does not record
    std::this_thread::sleep_for(300ms);
    const auto s = fetch_status(d.http_port);
    ASSERT_TRUE(s.has_value());
    EXPECT_EQ((*s)["recordings"]["written"].get<int>(), 0);
    EXPECT_FALSE((*s)["recordings"]["active"].get<bool>());
    EXPECT_TRUE(fs::is_empty(recs));
    const auto st = d.proc.stop(SIGTERM, 10s);
    ASSERT_TRUE(st);
    EXPECT_EQ(WEXITSTATUS(*st), 0) << d.proc.log();
}

TEST(SeamtrackdSequenceRecording, ADiskFullDuringARecordingIsCountedAndSteeringStaysValid) {
    // A 4 MiB tmpfs of its own (a private mount namespace), as the snapshot test does: a 3 s
    // recording of 640x480 PNGs (~190 kB each) fills it; a short one fits once that is gone.
    ASSERT_EQ(std::system("command -v unshare > /dev/null && command -v nsenter > /dev/null"), 0)
        << "unshare / nsenter missing (Debian util-linux, installed by scripts/setup.sh)";
    if (std::system("unshare -m true > /dev/null 2>&1") != 0)
        GTEST_SKIP() << "this machine cannot run unshare -m (needs CAP_SYS_ADMIN) for a private tmpfs";
    const std::string dir = temp_dir("seqrec-diskfull");
    const std::string recs = dir + "/recordings";
    fs::create_directories(recs);
    write_file(dir + "/seamtrack.yaml", file_camera_yaml(kDataset, 25, true) +
                                            "http: {allow_write: true, write_min_interval_ms: 0}\n"
                                            "recording: {sequences_dir: \"" + recs + "\", pretrigger_s: 0.2}\n");
    const std::uint16_t modbus_port = free_port(), http_port = free_port();
    const std::string inner = "mount -t tmpfs -o size=4m tmpfs " + shell_quote(recs) + " && exec " +
                              shell_quote(bin_dir() + "/seamtrackd") + " --config " +
                              shell_quote(dir + "/seamtrack.yaml") + " --modbus-listen 127.0.0.1:" +
                              std::to_string(modbus_port) + " --http-listen 127.0.0.1:" + std::to_string(http_port);
    ChildProcess proc;
    proc.start({"/usr/bin/unshare", "-m", "--propagation", "private", "/bin/sh", "-c", inner}, dir + "/seamtrackd.log");
    ASSERT_TRUE(wait_for([&] { return proc.running() && http::fetch(http_port, "/healthz").has_value(); }, 20s, 50ms))
        << proc.log();
    const std::string ns = "nsenter -t " + std::to_string(proc.pid()) + " -m ";
    MockPlc plc(modbus_port);
    ASSERT_TRUE(wait_for([&] { return plc.connect(); }, 5s));
    ASSERT_TRUE(wait_for([&] { auto r = plc.read_all(); return r && bit(*r, sb::valid); }, 20s, 50ms)) << proc.log();

    const auto r = post(http_port, "/record?seconds=3");
    ASSERT_TRUE(r.has_value());
    ASSERT_EQ(r->status, 202) << r->body;
    // While the disk fills and the recording fails: every Modbus read answered, valid and fresh.
    const auto end = std::chrono::steady_clock::now() + 4s;
    int reads = 0, valid = 0;
    std::uint32_t first = 0, last = 0;
    while (std::chrono::steady_clock::now() < end) {
        const auto m = plc.read_all();
        ASSERT_TRUE(m.has_value()) << "a Modbus read failed during the recording";
        ++reads;
        if (bit(*m, sb::valid)) {
            ++valid;
            EXPECT_LE((*m)[reg::age_ms], (*m)[reg::stale_limit_ms]) << "valid but stale";
            const std::uint32_t seq = u32(*m, reg::sequence);
            if (first == 0) first = seq;
            EXPECT_GE(seq, last);
            last = seq;
        }
        std::this_thread::sleep_for(20ms);
    }
    EXPECT_GT(valid, reads * 8 / 10) << "only " << valid << " of " << reads << " reads valid";
    EXPECT_GT(last, first) << "results stopped coming";
    ASSERT_TRUE(wait_for([&] {
        return metric(http_port, "seamtrack_sequence_recordings_total{result=\"failed\"}") >= 1;
    }, 10s, 100ms)) << proc.log();
    EXPECT_EQ(metric(http_port, "seamtrack_sequence_recording_ok"), 0);
    const auto s = fetch_status(http_port);
    ASSERT_TRUE(s.has_value());
    const std::string err = (*s)["recordings"]["last_error"].get<std::string>();
    EXPECT_NE(err.find("No space left on device"), std::string::npos) << err;
    // Nothing half-written left in the folder.
    int ls = 0;
    const std::string left = run(ns + "ls -A " + shell_quote(recs), ls);
    EXPECT_EQ(left, "") << "left behind: " << left;

    // The failed one is gone, so a short recording fits again.
    const auto r2 = post(http_port, "/record?seconds=0.3");
    ASSERT_TRUE(r2.has_value());
    ASSERT_EQ(r2->status, 202) << r2->body;
    ASSERT_TRUE(wait_for([&] {
        return metric(http_port, "seamtrack_sequence_recordings_total{result=\"written\"}") >= 1;
    }, 10s, 100ms)) << proc.log();
    EXPECT_EQ(metric(http_port, "seamtrack_sequence_recording_ok"), 1);
    EXPECT_NE(proc.log().find("recordings are written again"), std::string::npos);
    EXPECT_TRUE(proc.running());
    const auto rc = proc.stop(SIGTERM, 10s);
    ASSERT_TRUE(rc.has_value()) << proc.log();
    EXPECT_EQ(*rc, 0) << proc.log();
}
