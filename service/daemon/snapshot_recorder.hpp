// Snapshots to disk for later diagnosis (config `recording`): the frame whose
// result turned from valid to not valid, and optionally one every N ms, as
// JPEG files in one folder, the newest `keep` kept. The engine thread only
// hands over a shared pointer (observe() never touches the disk and never
// waits); one writer thread encodes and writes. A write that fails (disk full,
// folder missing or unwritable) is counted, logged once per streak and shown
// in /status and the metrics; it never stops the service.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "clock/steady_clock.hpp"
#include "service/config/service_config.hpp"
#include "service/daemon/pipeline.hpp"

namespace seamtrack::service {

struct RecorderStats {
    bool enabled = false;          // dir set
    std::string dir;
    std::uint64_t written = 0;     // files written
    std::uint64_t failed = 0;      // writes that failed (nothing left behind)
    std::uint64_t skipped = 0;     // triggers dropped: writer still busy, or within min_interval
    bool ok = true;                // the last write attempt succeeded (true before the first)
    std::string last_error;        // of the newest failure ("" = none yet)
    std::string last_file;         // newest file written (name only)
};

class SnapshotRecorder {
public:
    // clock: when a write finished (its error log is rate-limited by it).
    SnapshotRecorder(RecordingConfig cfg, int jpeg_quality, std::shared_ptr<const Clock> clock = steady_clock());
    ~SnapshotRecorder();
    SnapshotRecorder(const SnapshotRecorder&) = delete;
    SnapshotRecorder& operator=(const SnapshotRecorder&) = delete;

    void start();  // the writer thread (also when off: a reload may turn it on)
    void stop();   // a write in progress finishes; idempotent

    // Engine thread, once per result (snap null: a refused frame, not valid).
    // Never blocks on the writer or the disk.
    void observe(const std::shared_ptr<const SnapshotData>& snap, bool valid,
                 SteadyTime now);
    // Configuration reload: takes effect from the next trigger.
    void reconfigure(RecordingConfig cfg, int jpeg_quality);
    RecorderStats stats() const;

private:
    struct Job {
        std::shared_ptr<const SnapshotData> snap;
        bool valid = false;
        std::string reason;
    };
    void writer_loop();
    void write(const Job& job, const RecordingConfig& cfg, int quality);
    void prune(const std::string& dir, std::size_t keep);

    mutable std::mutex mu_;
    std::condition_variable cv_;
    RecordingConfig cfg_;
    int quality_;
    std::shared_ptr<const Clock> clock_;
    bool stop_ = false;
    std::unique_ptr<Job> pending_;   // at most one waiting
    // Engine thread state (under mu_ as well: observe() is short).
    bool prev_valid_ = false;
    SteadyTime last_invalid_{}, last_periodic_{};
    RecorderStats stats_;
    SteadyTime last_error_log_{};
    std::thread thread_;
};

}  // namespace seamtrack::service
