#include "service/daemon/sequence_recorder.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <spdlog/spdlog.h>

#include "dataset/dataset.hpp"
#include "dataset/recording.hpp"

namespace seamtrack::service {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr std::size_t kMiB = std::size_t{1024} * 1024;
constexpr const char* kPrefix = "rec-";
constexpr int kRowStep = 16;  // results.csv / predictions.csv give the lines every 16 rows

std::string utc_stamp(std::chrono::system_clock::time_point t) {
    const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(t.time_since_epoch()).count();
    const std::time_t secs = static_cast<std::time_t>(ms / 1000);
    std::tm tm{};
    gmtime_r(&secs, &tm);
    char buf[40];
    std::snprintf(buf, sizeof buf, "%04d%02d%02dT%02d%02d%02d.%03dZ", tm.tm_year + 1900, tm.tm_mon + 1, tm.tm_mday,
                  tm.tm_hour, tm.tm_min, tm.tm_sec, static_cast<int>(ms % 1000));
    return buf;
}

std::string errno_text(const std::string& what, const std::string& path, int err) {
    return what + " " + path + ": " + std::strerror(err);
}

std::string write_file(const std::string& path, const void* data, std::size_t size) {
    const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd < 0) return errno_text("cannot create", path, errno);
    const auto* p = static_cast<const unsigned char*>(data);
    std::size_t done = 0;
    while (done < size) {
        const ssize_t n = ::write(fd, p + done, size - done);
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
std::string write_text(const fs::path& path, const std::string& text) {
    return write_file(path.string(), text.data(), text.size());
}

double seconds_of(SteadyTime t) { return std::chrono::duration<double>(t.time_since_epoch()).count(); }

bool safe_name(const std::string& n) {
    if (n.rfind(kPrefix, 0) != 0 || n.size() > 120 || n.find("..") != std::string::npos) return false;
    return std::all_of(n.begin(), n.end(), [](char c) {
        return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '-' || c == '_' ||
               c == '.';
    });
}

std::uint64_t folder_bytes(const fs::path& dir) {
    std::uint64_t total = 0;
    std::error_code ec;
    for (fs::recursive_directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
        if (it->is_regular_file(ec)) total += it->file_size(ec);
    }
    return total;
}

// The complete recordings in dir (hidden .tmp folders of one being written are not), by name = by time.
std::vector<std::string> recording_names(const std::string& dir) {
    std::vector<std::string> names;
    std::error_code ec;
    for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
        const std::string n = it->path().filename().string();
        if (safe_name(n) && it->is_directory(ec) && fs::is_regular_file(it->path() / "meta.json", ec))
            names.push_back(n);
    }
    std::sort(names.begin(), names.end());
    return names;
}

std::vector<int> recording_rows(int height) {
    std::vector<int> rows;
    for (int y = 0; y < height; y += kRowStep) rows.push_back(y);
    if (rows.empty() || rows.back() != height - 1) rows.push_back(height - 1);
    return rows;
}

}  // namespace

std::size_t SequenceRecorder::entry_bytes(const SnapshotData& s) {
    std::size_t b = s.gray.total() * s.gray.elemSize() + sizeof(SnapshotData);
    if (s.engine_before) b += sizeof(vision::EngineState) + s.engine_before->tracker.size() * sizeof(double);
    return b;
}

SequenceRecorder::SequenceRecorder(RecordingConfig cfg, RecordingContext ctx, std::shared_ptr<const Clock> clock)
    : cfg_(std::move(cfg)), ctx_(std::move(ctx)), clock_(std::move(clock)) {
    if (!clock_) throw std::invalid_argument("SequenceRecorder: null clock");
    stats_.enabled = !cfg_.sequences_dir.empty();
    stats_.dir = cfg_.sequences_dir;
}

SequenceRecorder::~SequenceRecorder() { stop(); }

void SequenceRecorder::start() {
    std::lock_guard lk(mu_);
    if (thread_.joinable()) return;
    stop_ = false;
    thread_ = std::thread([this] { writer_loop(); });
}

void SequenceRecorder::stop() {
    {
        std::lock_guard lk(mu_);
        stop_ = true;
    }
    cv_.notify_all();
    if (thread_.joinable()) thread_.join();
    std::lock_guard lk(mu_);
    queue_.clear();
    queue_bytes_ = 0;
    ring_.clear();
    ring_bytes_ = 0;
}

void SequenceRecorder::reconfigure(RecordingConfig cfg) {
    std::lock_guard lk(mu_);
    if (cfg.sequences_dir != cfg_.sequences_dir) {
        stats_.ok = true;
        stats_.last_error.clear();
    }
    cfg_ = std::move(cfg);
    stats_.enabled = !cfg_.sequences_dir.empty();
    stats_.dir = cfg_.sequences_dir;
    trim_ring_locked();
}

bool SequenceRecorder::wants_engine_state() const {
    std::lock_guard lk(mu_);
    return !cfg_.sequences_dir.empty();
}

void SequenceRecorder::trim_ring_locked() {
    const std::size_t cap = cfg_.pretrigger_mb * kMiB;
    const auto span = std::chrono::duration_cast<SteadyTime::duration>(std::chrono::duration<double>(cfg_.pretrigger_s));
    while (!ring_.empty() &&
           (ring_bytes_ > cap || cfg_.sequences_dir.empty() ||
            ring_.back().snap->published.capture_time - ring_.front().snap->published.capture_time > span)) {
        ring_bytes_ -= entry_bytes(*ring_.front().snap);
        ring_.pop_front();
    }
}

void SequenceRecorder::observe(const std::shared_ptr<const SnapshotData>& snap, bool valid) {
    bool wake = false;
    {
        std::lock_guard lk(mu_);
        const bool was_valid = prev_valid_;
        prev_valid_ = valid;
        if (!snap || stop_ || cfg_.sequences_dir.empty()) return;
        last_sequence_ = snap->published.sequence;
        const Entry e{snap, valid};
        const std::size_t bytes = entry_bytes(*snap);
        if (job_ && job_->taking) {
            wake = true;
            // The writer may fall behind (a slow disk, a fast camera); what waits for it is
            // bounded: beyond twice the ring (and 64 MB) the recording is given up.
            const std::size_t queue_cap = 2 * cfg_.pretrigger_mb * kMiB + 64 * kMiB;
            if (snap->published.capture_time > job_->until) {
                job_->taking = false;
            } else if (queue_bytes_ + bytes > queue_cap) {
                job_->abandoned = "the writer fell too far behind (" + std::to_string(queue_bytes_ / kMiB) +
                                  " MB waiting); recording " + job_->name + " given up";
                job_->taking = false;
                queue_.clear();
                queue_bytes_ = 0;
                job_->frames_queued = 0;
            } else {
                queue_.push_back(e);
                queue_bytes_ += bytes;
                ++job_->frames_queued;
            }
        }
        ring_.push_back(e);
        ring_bytes_ += bytes;
        trim_ring_locked();
        if (cfg_.sequence_on_invalid && was_valid && !valid && !job_) {
            Job j;
            j.name = std::string(kPrefix) + utc_stamp(std::chrono::system_clock::now()) + "-seq" +
                     std::to_string(snap->published.sequence) + "-invalid";
            j.reason = "invalid";
            j.until = snap->published.capture_time +
                      std::chrono::duration_cast<SteadyTime::duration>(
                          std::chrono::duration<double>(cfg_.sequence_after_s));
            j.pretrigger_frames = ring_.size() - 1;
            j.frames_queued = ring_.size();
            for (const Entry& r : ring_) {
                queue_.push_back(r);
                queue_bytes_ += entry_bytes(*r.snap);
            }
            job_ = j;
            stats_.active = true;
            stats_.active_name = j.name;
            wake = true;
        }
    }
    if (wake) cv_.notify_one();
}

int SequenceRecorder::trigger(double seconds, const std::string& reason, std::string& message) {
    {
        std::lock_guard lk(mu_);
        if (cfg_.sequences_dir.empty() || stop_) {
            ++stats_.refused;
            message = "recording is off (recording.sequences_dir is not set)";
            return 503;
        }
        if (!(seconds > 0 && seconds <= cfg_.max_seconds)) {
            message = "seconds must be in (0, " + eval::format_number(cfg_.max_seconds) + "] (recording.max_seconds)";
            return 400;
        }
        if (job_) {
            ++stats_.refused;
            message = "a recording is already being taken: " + job_->name;
            return 409;
        }
        const SteadyTime now = clock_->now();
        Job j;
        const std::uint64_t seq = last_sequence_;
        j.name = std::string(kPrefix) + utc_stamp(std::chrono::system_clock::now()) + "-seq" + std::to_string(seq) +
                 "-" + reason;
        j.reason = reason;
        j.until = now + std::chrono::duration_cast<SteadyTime::duration>(std::chrono::duration<double>(seconds));
        j.pretrigger_frames = ring_.size();
        j.frames_queued = ring_.size();
        for (const Entry& r : ring_) {
            queue_.push_back(r);
            queue_bytes_ += entry_bytes(*r.snap);
        }
        job_ = j;
        stats_.active = true;
        stats_.active_name = j.name;
        message = j.name;
    }
    cv_.notify_one();
    return 202;
}

SequenceRecorderStats SequenceRecorder::stats() const {
    std::lock_guard lk(mu_);
    SequenceRecorderStats s = stats_;
    s.ring_frames = ring_.size();
    s.ring_bytes = ring_bytes_;
    s.ring_seconds = ring_.size() < 2 ? 0.0
                                      : std::chrono::duration<double>(ring_.back().snap->published.capture_time -
                                                                      ring_.front().snap->published.capture_time)
                                            .count();
    return s;
}

void SequenceRecorder::fail_locked(const std::string& error) {
    ++stats_.failed;
    stats_.last_error = error;
    const auto now = clock_->now();
    if (stats_.ok || now - last_error_log_ >= std::chrono::minutes(1)) {
        spdlog::error("recording: {} ({} failed so far; steering goes on)", error, stats_.failed);
        last_error_log_ = now;
    }
    stats_.ok = false;
}

std::string SequenceRecorder::write_frame(const fs::path& tmp, std::size_t i, const Entry& e, std::string& results,
                                          std::uint64_t& bytes) {
    const SnapshotData& s = *e.snap;
    std::vector<unsigned char> png;
    try {
        if (!cv::imencode(".png", s.gray, png, {cv::IMWRITE_PNG_COMPRESSION, 1}))
            return "cannot encode frame " + std::to_string(i) + " as PNG";
    } catch (const std::exception& ex) {
        return std::string("cannot encode frame as PNG: ") + ex.what();
    }
    const fs::path p = eval::frame_path(tmp, i);
    if (std::string err = write_file(p.string(), png.data(), png.size()); !err.empty()) return err;
    bytes += png.size();

    eval::RecordedResult r;
    r.frame = static_cast<std::int64_t>(i);
    r.sequence = s.published.sequence;
    r.camera_frame_id = s.published.frame_id;
    r.engine_frame_id = s.engine_frame_id;
    r.capture_time_s = seconds_of(s.published.capture_time);
    r.travel_mm = s.travel_mm;
    r.engine_reset = s.engine_reset;
    r.mode = eval::mode_name(s.result.mode);
    r.offset_mm = s.result.offset_mm;
    r.spacing_mm = s.result.spacing_mm;
    r.heading_deg = s.result.heading_deg;
    r.curvature_per_m = s.result.curvature_per_m;
    r.confidence = s.result.confidence;
    r.found = s.result.found;
    r.valid = e.valid;
    const std::vector<int> rows = recording_rows(s.gray.rows);
    for (int line = 0; line < 2; ++line) {
        for (int y : rows) {
            const double x = s.result.found ? s.result.model.x(line, y) : NAN;
            r.x[static_cast<std::size_t>(line)].push_back(std::isfinite(x) ? x : NAN);
        }
    }
    results += eval::format_result_row(r) + "\n";
    return {};
}

std::string SequenceRecorder::finish(const fs::path& tmp, const fs::path& final_dir, const Job& job,
                                     std::size_t frames, const std::string& results, const Entry& first,
                                     SteadyTime last_capture) {
    const SnapshotData& s0 = *first.snap;
    const int height = s0.gray.rows, width = s0.gray.cols;
    const std::vector<int> rows = recording_rows(height);
    if (std::string err = write_text(tmp / eval::kResultsFile, eval::results_header(rows) + "\n" + results);
        !err.empty())
        return err;
    // The same lines in the prediction format (seamtrack eval --predictions, seamtrack score).
    {
        eval::SeamTable t;
        t.columns = eval::row_columns(rows);
        t.has_confidence = true;
        const auto parsed = eval::parse_results(eval::results_header(rows) + "\n" + results, "results", rows.size());
        for (const auto& r : parsed) {
            for (int line = 0; line < 2; ++line) {
                eval::SeamEntry e;
                const double c = r.confidence[static_cast<std::size_t>(line)];
                e.confidence = std::isnan(c) ? 0.0 : std::clamp(c, 0.0, 1.0);
                e.x = r.x[static_cast<std::size_t>(line)];
                t.entries[{r.frame, line}] = std::move(e);
            }
        }
        if (std::string err = write_text(tmp / eval::kRecordedPredictionsFile, eval::format_table(t)); !err.empty())
            return err;
    }
    const bool has_state = s0.engine_before != nullptr;
    if (has_state) {
        if (std::string err = write_text(tmp / eval::kEngineStateFile, eval::format_engine_state(*s0.engine_before));
            !err.empty())
            return err;
    }
    const vision::CameraGeometry& cam = ctx_.camera;
    const double torch = s0.result.torch_row;
    const int ref_row = static_cast<int>(std::lround(torch));
    vision::DetectorConfig det = ctx_.detector;
    det.line_spacing_mm = s0.engine_spacing_mm > 0 ? s0.engine_spacing_mm : det.line_spacing_mm;
    eval::DatasetMeta m;
    m.name = job.name;
    m.width = width;
    m.height = height;
    // The rate the frames came at (meta.json's fps must be > 0 when given).
    m.fps = ctx_.fps;
    if (frames >= 2 && last_capture > s0.published.capture_time)
        m.fps = static_cast<double>(frames - 1) /
                std::chrono::duration<double>(last_capture - s0.published.capture_time).count();
    m.frames = static_cast<int>(frames);
    m.rows = rows;
    m.camera = cam;
    m.travel_mm_per_frame = ctx_.tracking.travel_mm_per_frame;
    m.line_spacing_mm = det.line_spacing_mm;
    m.ref_row = ref_row;
    m.mm_per_px_at_ref = cam.mm_per_px(ref_row);
    json meta = eval::meta_json(m);
    json cfg = json::object();
    for (const auto& [k, v] : ctx_.config) cfg[k] = v;
    meta["recording"] = {
        {"trigger", job.reason},
        {"created_utc", utc_stamp(std::chrono::system_clock::now())},
        {"pretrigger_frames", job.pretrigger_frames},
        {"first_sequence", s0.published.sequence},
        {"start_state", has_state ? json(eval::kEngineStateFile) : json(nullptr)},
        {"results", eval::kResultsFile},
        {"predictions", eval::kRecordedPredictionsFile},
        {"engine", json::parse(eval::recorded_engine_json(det, ctx_.tracking, ctx_.min_confidence))},
        {"config", cfg}};
    if (std::string err = write_text(tmp / "meta.json", meta.dump(1) + "\n"); !err.empty()) return err;
    if (::rename(tmp.c_str(), final_dir.c_str()) != 0) return errno_text("cannot rename to", final_dir.string(), errno);
    return {};
}

void SequenceRecorder::writer_loop() {
    std::unique_lock lk(mu_);
    // The recording being written: its folder, frames so far, results, first frame, error.
    fs::path tmp, final_dir;
    std::size_t frames = 0;
    std::uint64_t bytes = 0;
    std::string results, error;
    std::optional<Entry> first;
    SteadyTime last_capture{};
    bool started = false;
    auto reset_job = [&] {
        tmp.clear();
        final_dir.clear();
        frames = 0;
        bytes = 0;
        results.clear();
        error.clear();
        first.reset();
        started = false;
    };
    for (;;) {
        cv_.wait_for(lk, std::chrono::milliseconds(100),
                     [&] { return stop_ || (job_ && (!queue_.empty() || !job_->taking)); });
        if (stop_) {
            if (started) {
                std::error_code ec;
                fs::remove_all(tmp, ec);
            }
            return;
        }
        if (!job_) continue;
        // No frame came after the end (camera lost, a file source at its end): complete it anyway.
        if (job_->taking && queue_.empty() && clock_->now() > job_->until + std::chrono::milliseconds(500))
            job_->taking = false;
        if (job_->taking && queue_.empty()) continue;
        const RecordingConfig cfg = cfg_;
        const Job job = *job_;
        if (!started) {
            started = true;
            final_dir = fs::path(cfg.sequences_dir) / job.name;
            tmp = fs::path(cfg.sequences_dir) / ("." + job.name + ".tmp");
            lk.unlock();
            std::error_code ec;
            fs::create_directories(tmp / "frames", ec);
            if (ec) error = "cannot create folder " + (tmp / "frames").string() + ": " + ec.message();
            lk.lock();
            continue;
        }
        if (!queue_.empty()) {
            const Entry e = std::move(queue_.front());
            queue_.pop_front();
            queue_bytes_ -= std::min(queue_bytes_, entry_bytes(*e.snap));
            lk.unlock();
            if (error.empty()) {
                if (!first) first = e;
                last_capture = e.snap->published.capture_time;
                error = write_frame(tmp, frames, e, results, bytes);
                if (error.empty()) ++frames;
                if (error.empty() && bytes > cfg.sequences_max_mb * kMiB)
                    error = "recording " + job.name + " would exceed recording.sequences_max_mb (" +
                            std::to_string(cfg.sequences_max_mb) + " MB)";
            }
            lk.lock();
            if (!error.empty() && job_->taking) {
                // Give up at once: no more frames for this one.
                job_->taking = false;
                queue_.clear();
                queue_bytes_ = 0;
            }
            continue;
        }
        // Every frame taken and written: complete it (or remove what a failure left).
        lk.unlock();
        if (error.empty() && !job.abandoned.empty()) error = job.abandoned;
        if (error.empty() && frames == 0) error = "no frames arrived for recording " + job.name;
        if (error.empty()) {
            try {
                error = finish(tmp, final_dir, job, frames, results, *first, last_capture);
            } catch (const std::exception& ex) {
                error = std::string("recording not written: ") + ex.what();
            }
        }
        if (error.empty()) {
            prune(cfg.sequences_dir, cfg.sequences_keep, cfg.sequences_max_mb * kMiB, job.name);
        } else {
            std::error_code ec;
            fs::remove_all(tmp, ec);  // nothing half-written stays behind
        }
        lk.lock();
        if (error.empty()) {
            ++stats_.written;
            stats_.frames_written += frames;
            stats_.last_recording = job.name;
            if (!stats_.ok) spdlog::info("recording: recordings are written again ({})", cfg.sequences_dir);
            stats_.ok = true;
            spdlog::info("recording: {} written ({} frames, {} before the trigger)", job.name, frames,
                         job.pretrigger_frames);
        } else {
            fail_locked(error);
        }
        job_.reset();
        stats_.active = false;
        stats_.active_name.clear();
        reset_job();
    }
}

void SequenceRecorder::prune(const std::string& dir, std::size_t keep, std::uint64_t max_bytes,
                             const std::string& newest) {
    std::vector<std::string> names = recording_names(dir);
    std::vector<std::uint64_t> sizes;
    std::uint64_t total = 0;
    for (const auto& n : names) {
        sizes.push_back(folder_bytes(fs::path(dir) / n));
        total += sizes.back();
    }
    std::size_t count = names.size();
    // Oldest first; the one just written always stays.
    for (std::size_t i = 0; i < names.size() && (count > keep || total > max_bytes); ++i) {
        if (names[i] == newest) continue;
        std::error_code ec;
        fs::remove_all(fs::path(dir) / names[i], ec);
        if (!ec) {
            --count;
            total -= sizes[i];
            spdlog::info("recording: {} removed (recording.sequences_keep / sequences_max_mb)", names[i]);
        }
    }
}

std::vector<RecordingInfo> SequenceRecorder::list() const {
    std::string dir;
    {
        std::lock_guard lk(mu_);
        dir = cfg_.sequences_dir;
    }
    std::vector<RecordingInfo> out;
    if (dir.empty()) return out;
    for (const std::string& n : recording_names(dir)) {
        RecordingInfo info;
        info.name = n;
        const fs::path p = fs::path(dir) / n;
        info.bytes = folder_bytes(p);
        try {
            const json meta = json::parse(eval::read_text_file(p / "meta.json"));
            info.frames = meta.value("frames", 0);
            if (meta.contains("recording")) info.trigger = meta["recording"].value("trigger", "");
        } catch (const std::exception&) {
            // Listed with what is known; a broken meta.json shows as 0 frames.
        }
        out.push_back(std::move(info));
    }
    return out;
}

std::optional<fs::path> SequenceRecorder::find(const std::string& name) const {
    if (!safe_name(name)) return std::nullopt;
    std::string dir;
    {
        std::lock_guard lk(mu_);
        dir = cfg_.sequences_dir;
    }
    if (dir.empty()) return std::nullopt;
    const fs::path p = fs::path(dir) / name;
    std::error_code ec;
    if (!fs::is_directory(p, ec) || !fs::is_regular_file(p / "meta.json", ec)) return std::nullopt;
    return p;
}

}  // namespace seamtrack::service
