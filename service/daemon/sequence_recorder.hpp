// Recordings in the dataset format (config recording.sequences_dir,
// docs/operations.md "Recording and replaying"): POST /record?seconds=N, or
// automatically around a valid -> not valid transition, writes one folder
// with meta.json (geometry, engine settings, the configuration), the frames as
// lossless PNG, results.csv (what was published for each frame) and the
// engine's exact state before the first frame, so that a replay reproduces
// the results bit for bit.
//
// The engine thread only hands over shared pointers (observe() never touches
// the disk and never waits): the newest frames stay in a pre-trigger ring in
// memory (recording.pretrigger_s, at most recording.pretrigger_mb), and a
// recording starts with the ring's frames. One writer thread encodes and
// writes; a recording that fails (disk full, folder unwritable, the writer too
// far behind) is removed, counted and shown in /status and the metrics; it
// never stops or slows steering. The newest sequences_keep recordings are kept,
// within sequences_max_mb.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <filesystem>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "clock/steady_clock.hpp"
#include "service/config/service_config.hpp"
#include "service/daemon/pipeline.hpp"

namespace seamtrack::service {

struct SequenceRecorderStats {
    bool enabled = false;              // sequences_dir set
    std::string dir;
    bool active = false;               // a recording is being taken or written
    std::string active_name;
    std::uint64_t written = 0;         // recordings completed
    std::uint64_t failed = 0;          // recordings given up (nothing left behind)
    std::uint64_t refused = 0;         // triggers while one was active, or while off
    std::uint64_t frames_written = 0;  // frames of all recordings
    bool ok = true;                    // the last recording succeeded (true before the first)
    std::string last_error;
    std::string last_recording;        // name of the newest one written
    std::size_t ring_frames = 0, ring_bytes = 0;
    double ring_seconds = 0;
};

// What the live service knows about how it runs, written into meta.json.
struct RecordingContext {
    vision::CameraGeometry camera;
    vision::DetectorConfig detector;
    vision::TrackingConfig tracking;
    double min_confidence = 0.5;
    double fps = 0;                                               // nominal camera rate (0: unknown)
    std::vector<std::pair<std::string, std::string>> config;      // every key, as to_yaml() writes it
};

// One recording on disk (GET /recordings).
struct RecordingInfo {
    std::string name;
    std::uint64_t bytes = 0;
    int frames = 0;
    std::string trigger;
};

class SequenceRecorder {
public:
    SequenceRecorder(RecordingConfig cfg, RecordingContext ctx, std::shared_ptr<const Clock> clock = steady_clock());
    ~SequenceRecorder();
    SequenceRecorder(const SequenceRecorder&) = delete;
    SequenceRecorder& operator=(const SequenceRecorder&) = delete;

    void start();  // the writer thread
    void stop();   // a recording in progress is given up (removed); idempotent

    // Engine thread, once per result (snap null: a refused frame, not kept). Never blocks
    // on the writer or the disk.
    void observe(const std::shared_ptr<const SnapshotData>& snap, bool valid);
    // Any thread: record from the oldest frame of the ring until `seconds` after now.
    // Returns the HTTP status: 202 (message = the recording's name), 400 seconds not in
    // (0, recording.max_seconds], 409 one is already being taken, 503 off (the last two
    // counted as refused).
    int trigger(double seconds, const std::string& reason, std::string& message);
    void reconfigure(RecordingConfig cfg);
    // Whether the pipeline must save the engine's state for each frame.
    bool wants_engine_state() const;
    SequenceRecorderStats stats() const;

    // The recordings in the folder, oldest first (any thread; reads the disk).
    std::vector<RecordingInfo> list() const;
    // NAME's folder if it is a complete recording in the folder (a safe name), else nullopt.
    std::optional<std::filesystem::path> find(const std::string& name) const;

    // Bytes a ring entry is counted as (frame pixels + engine state).
    static std::size_t entry_bytes(const SnapshotData& s);

private:
    struct Entry {
        std::shared_ptr<const SnapshotData> snap;
        bool valid = false;
    };
    struct Job {
        std::string name, reason;
        SteadyTime until{};
        std::size_t pretrigger_frames = 0;
        bool taking = true;        // frames still being added by the engine thread
        std::size_t frames_queued = 0;
        std::string abandoned;     // why it was given up while being taken ("" = not)
    };
    void trim_ring_locked();
    void writer_loop();
    // Writer thread: frame i of the current recording into tmp; "" or the error.
    std::string write_frame(const std::filesystem::path& tmp, std::size_t i, const Entry& e, std::string& results,
                            std::uint64_t& bytes);
    std::string finish(const std::filesystem::path& tmp, const std::filesystem::path& final_dir, const Job& job,
                       std::size_t frames, const std::string& results, const Entry& first,
                       SteadyTime last_capture);
    void prune(const std::string& dir, std::size_t keep, std::uint64_t max_bytes, const std::string& newest);
    void fail_locked(const std::string& error);

    mutable std::mutex mu_;
    std::condition_variable cv_;
    RecordingConfig cfg_;
    RecordingContext ctx_;
    std::shared_ptr<const Clock> clock_;
    bool stop_ = false;
    std::deque<Entry> ring_;
    std::size_t ring_bytes_ = 0;
    std::optional<Job> job_;
    std::deque<Entry> queue_;        // frames of job_ for the writer
    std::size_t queue_bytes_ = 0;
    bool prev_valid_ = false;
    std::uint64_t last_sequence_ = 0;  // of the newest result seen (names a recording)
    SequenceRecorderStats stats_;
    SteadyTime last_error_log_{};
    std::thread thread_;
};

}  // namespace seamtrack::service
