#include "service/daemon/snapshot_recorder.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <vector>

#include <spdlog/spdlog.h>

#include "service/daemon/snapshot_render.hpp"

namespace seamtrack::service {

namespace fs = std::filesystem;

namespace {

constexpr const char* kPrefix = "seamtrack-";
constexpr const char* kSuffix = ".jpg";

// "seamtrack-20261215T015012.345Z-seq0000000123-invalid.jpg": names sort by time.
std::string file_name(std::chrono::system_clock::time_point t, std::uint64_t sequence, const std::string& reason) {
    const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(t.time_since_epoch()).count();
    const std::time_t secs = static_cast<std::time_t>(ms / 1000);
    std::tm tm{};
    gmtime_r(&secs, &tm);
    char buf[96];
    std::snprintf(buf, sizeof buf, "%s%04d%02d%02dT%02d%02d%02d.%03dZ-seq%010llu-%s%s", kPrefix, tm.tm_year + 1900,
                  tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec, static_cast<int>(ms % 1000),
                  static_cast<unsigned long long>(sequence), reason.c_str(), kSuffix);
    return buf;
}

std::string errno_text(const std::string& what, const std::string& path, int err) {
    return what + " " + path + ": " + std::strerror(err);
}

// Writes all of data to path (created, truncated); "" or the error.
std::string write_file(const std::string& path, const std::vector<unsigned char>& data) {
    const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd < 0) return errno_text("cannot create", path, errno);
    std::size_t done = 0;
    while (done < data.size()) {
        const ssize_t n = ::write(fd, data.data() + done, data.size() - done);
        if (n < 0) {
            if (errno == EINTR) continue;
            const int err = errno;
            ::close(fd);
            return errno_text("cannot write", path, err);
        }
        done += static_cast<std::size_t>(n);
    }
    if (::close(fd) != 0) return errno_text("cannot close", path, errno);
    return {};
}

}  // namespace

SnapshotRecorder::SnapshotRecorder(RecordingConfig cfg, int jpeg_quality, std::shared_ptr<const Clock> clock)
    : cfg_(std::move(cfg)), quality_(jpeg_quality), clock_(std::move(clock)) {
    stats_.enabled = !cfg_.dir.empty();
    stats_.dir = cfg_.dir;
}

SnapshotRecorder::~SnapshotRecorder() { stop(); }

void SnapshotRecorder::start() {
    std::lock_guard lk(mu_);
    if (thread_.joinable()) return;
    stop_ = false;
    thread_ = std::thread([this] { writer_loop(); });
}

void SnapshotRecorder::stop() {
    {
        std::lock_guard lk(mu_);
        stop_ = true;
        pending_.reset();
    }
    cv_.notify_all();
    if (thread_.joinable()) thread_.join();
}

void SnapshotRecorder::reconfigure(RecordingConfig cfg, int jpeg_quality) {
    std::lock_guard lk(mu_);
    if (cfg.dir != cfg_.dir) {
        stats_.ok = true;  // a new folder gets a fresh start; the counters go on
        stats_.last_error.clear();
    }
    cfg_ = std::move(cfg);
    quality_ = jpeg_quality;
    stats_.enabled = !cfg_.dir.empty();
    stats_.dir = cfg_.dir;
}

void SnapshotRecorder::observe(const std::shared_ptr<const SnapshotData>& snap, bool valid,
                               SteadyTime now) {
    std::unique_lock lk(mu_);
    const bool was_valid = prev_valid_;
    prev_valid_ = valid;
    if (!snap || cfg_.dir.empty() || stop_) return;
    std::string reason;
    if (cfg_.on_invalid && was_valid && !valid) {
        if (now - last_invalid_ < cfg_.min_interval) {
            ++stats_.skipped;
        } else {
            reason = "invalid";
            last_invalid_ = now;
        }
    }
    if (reason.empty() && cfg_.every.count() > 0 && now - last_periodic_ >= cfg_.every) {
        reason = "periodic";
        last_periodic_ = now;
    }
    if (reason.empty()) return;
    if (pending_) {
        // The writer has not taken the previous one yet (slow disk): keep that one.
        ++stats_.skipped;
        return;
    }
    pending_ = std::make_unique<Job>(Job{snap, valid, std::move(reason)});
    lk.unlock();
    cv_.notify_one();
}

RecorderStats SnapshotRecorder::stats() const {
    std::lock_guard lk(mu_);
    return stats_;
}

void SnapshotRecorder::writer_loop() {
    std::unique_lock lk(mu_);
    for (;;) {
        cv_.wait(lk, [&] { return stop_ || pending_; });
        if (stop_) return;
        const std::unique_ptr<Job> job = std::move(pending_);
        const RecordingConfig cfg = cfg_;
        const int quality = quality_;
        lk.unlock();
        write(*job, cfg, quality);
        lk.lock();
    }
}

void SnapshotRecorder::write(const Job& job, const RecordingConfig& cfg, int quality) {
    std::string error;
    std::string name;
    try {
        std::error_code ec;
        fs::create_directories(cfg.dir, ec);  // an existing folder is fine
        if (ec && !fs::is_directory(cfg.dir)) {
            error = "cannot create folder " + cfg.dir + ": " + ec.message();
        } else {
            SnapshotContext ctx;
            ctx.valid = job.valid;
            ctx.age_ms = 0;  // recorded as it was published
            ctx.camera_state = "streaming";
            ctx.fault = job.snap->published.fault ? "frame fault" : "";
            ctx.quality = quality;
            const std::vector<unsigned char> jpg = render_snapshot_jpeg(*job.snap, ctx);
            name = file_name(std::chrono::system_clock::now(), job.snap->published.sequence, job.reason);
            const std::string final_path = (fs::path(cfg.dir) / name).string();
            const std::string tmp_path = (fs::path(cfg.dir) / ("." + name + ".tmp")).string();
            error = write_file(tmp_path, jpg);
            if (error.empty() && ::rename(tmp_path.c_str(), final_path.c_str()) != 0)
                error = errno_text("cannot rename to", final_path, errno);
            if (!error.empty()) ::unlink(tmp_path.c_str());  // nothing half-written stays behind
            if (error.empty()) prune(cfg.dir, cfg.keep);
        }
    } catch (const std::exception& e) {
        error = std::string("snapshot not written: ") + e.what();
    }

    const auto now = clock_->now();
    std::lock_guard lk(mu_);
    if (error.empty()) {
        ++stats_.written;
        stats_.last_file = name;
        if (!stats_.ok) spdlog::info("recording: snapshots are written again ({})", cfg.dir);
        stats_.ok = true;
        return;
    }
    ++stats_.failed;
    stats_.last_error = error;
    // One line when a streak of failures starts, then at most one a minute.
    if (stats_.ok || now - last_error_log_ >= std::chrono::minutes(1)) {
        spdlog::error("recording: {} ({} failed so far; the service goes on without snapshots)", error,
                      stats_.failed);
        last_error_log_ = now;
    }
    stats_.ok = false;
}

void SnapshotRecorder::prune(const std::string& dir, std::size_t keep) {
    std::vector<std::string> names;
    std::error_code ec;
    for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
        const std::string n = it->path().filename().string();
        if (n.rfind(kPrefix, 0) == 0 && n.size() > std::strlen(kSuffix) &&
            n.compare(n.size() - std::strlen(kSuffix), std::string::npos, kSuffix) == 0)
            names.push_back(n);
    }
    if (names.size() <= keep) return;
    std::sort(names.begin(), names.end());
    for (std::size_t i = 0; i + keep < names.size(); ++i) fs::remove(fs::path(dir) / names[i], ec);
}

}  // namespace seamtrack::service
