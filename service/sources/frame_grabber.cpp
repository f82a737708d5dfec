#include "service/sources/frame_grabber.hpp"

#include <algorithm>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <optional>
#include <utility>

#include <opencv2/core.hpp>

#include "clock/steady_clock.hpp"

namespace seamtrack::service {

namespace {

// What the sink (on the source's thread) and the grabbing thread share.
struct Slot {
    std::mutex mu;
    std::condition_variable cv;
    SteadyTime due = SteadyTime::min();  // the first frame captured at or after this is taken ...
    bool armed = true;                   // ... while armed
    std::optional<Frame> taken;
};

// Stops the source however the grab ends.
class StopGuard {
public:
    explicit StopGuard(FrameSource& s) : source_(s) {}
    ~StopGuard() { source_.stop(); }
    StopGuard(const StopGuard&) = delete;
    StopGuard& operator=(const StopGuard&) = delete;

private:
    FrameSource& source_;
};

std::string with_hint(std::string text, const std::string& hint) {
    if (!hint.empty()) text += " " + hint;
    return text;
}

// A source's reason without its own "cannot open camera ADDR: " or "camera ADDR: "
// prefix (the refusal names the camera itself).
std::string without_camera_prefix(const std::string& why) {
    for (const std::string prefix : {"cannot open camera ", "camera "}) {
        if (why.rfind(prefix, 0) != 0) continue;
        const std::size_t colon = why.find(": ", prefix.size());
        if (colon != std::string::npos && why.find(' ', prefix.size()) > colon) return why.substr(colon + 2);
    }
    return why;
}

std::string size_text(int w, int h) { return std::to_string(w) + "x" + std::to_string(h); }

// Throws when the stats say the grab cannot go on; `streamed`: the source was seen streaming.
void check_source(const SourceStats& s, const GrabOptions& o, std::size_t grabbed, std::uint64_t rejected_before,
                  bool streamed) {
    const std::string cam = "camera " + o.camera;
    if (s.rejected_frames > rejected_before)
        throw GrabRefused(cam + " sent a frame that cannot be used: " + without_camera_prefix(s.last_error));
    if (!streamed && s.connect_failures > 0)
        throw GrabRefused(with_hint("cannot open " + cam + ": " + without_camera_prefix(s.last_error), o.open_hint));
    if (s.state == SourceState::kFinished)
        throw GrabRefused(cam + " ended after " + std::to_string(grabbed) + " of the " + std::to_string(o.count) +
                          " frames wanted (a file: source plays once when camera.loop is false)");
    if (streamed && (s.state == SourceState::kDisconnected || s.state == SourceState::kConnecting))
        throw GrabRefused(cam + " was lost after " + std::to_string(grabbed) + " of " + std::to_string(o.count) +
                          " frames" + (s.last_error.empty() ? std::string() : ": " + s.last_error));
}

void check_frame(const Frame& f, const GrabOptions& o, std::size_t index) {
    const bool grey = f.gray.type() == CV_8UC1;
    const bool size_ok = o.width <= 0 || (f.gray.cols == o.width && f.gray.rows == o.height);
    if (grey && size_ok && !f.gray.empty()) return;
    const std::string wanted = o.width > 0 ? size_text(o.width, o.height) + " 8-bit grey" : "8-bit grey";
    throw GrabRefused(with_hint("frame " + std::to_string(index + 1) + " from camera " + o.camera + " is " +
                                    size_text(f.gray.cols, f.gray.rows) + (grey ? "" : ", not 8-bit grey") +
                                    ", expected " + wanted,
                                o.size_hint));
}

}  // namespace

std::vector<Frame> grab_frames(FrameSource& source, const GrabOptions& o) {
    if (o.count == 0) throw std::invalid_argument("grab_frames: count must be >= 1");
    if (o.interval.count() < 0 || o.timeout.count() <= 0)
        throw std::invalid_argument("grab_frames: interval must be >= 0 and timeout > 0");
    // The clock the sources stamp capture_time with (clock/steady_clock.hpp).
    const std::shared_ptr<const Clock> clock = steady_clock();
    auto slot = std::make_shared<Slot>();
    FrameSource::Sink sink = [slot](Frame&& f) {
        std::lock_guard lk(slot->mu);
        if (!slot->armed || slot->taken || f.capture_time < slot->due) return;
        slot->taken = std::move(f);
        slot->cv.notify_all();
    };
    try {
        source.start(std::move(sink));
    } catch (const std::exception& e) {
        source.stop();
        throw GrabRefused(with_hint("cannot open camera " + o.camera + ": " + e.what(), o.open_hint));
    }
    const StopGuard guard(source);
    const std::uint64_t rejected_before = source.stats().rejected_frames;
    bool streamed = false;
    SteadyTime first{};
    std::vector<Frame> frames;
    frames.reserve(o.count);
    SteadyTime give_up = clock->now() + o.timeout;
    while (frames.size() < o.count) {
        std::optional<Frame> got;
        for (;;) {
            const SourceStats s = source.stats();  // before the slot: a frame delivered before it is seen
            streamed = streamed || s.state == SourceState::kStreaming;
            {
                std::unique_lock lk(slot->mu);
                if (slot->taken) {
                    got = std::move(slot->taken);
                    slot->taken.reset();
                    slot->armed = false;
                    break;
                }
            }
            check_source(s, o, frames.size(), rejected_before, streamed);
            const SteadyTime now = clock->now();
            if (now >= give_up)
                throw GrabRefused("no frame from camera " + o.camera + " within " + std::to_string(o.timeout.count()) +
                                  " ms (" + std::to_string(frames.size()) + " of " + std::to_string(o.count) +
                                  " grabbed, state " + to_string(s.state) +
                                  (s.last_error.empty() ? std::string() : ", last error: " + s.last_error) + ")");
            std::unique_lock lk(slot->mu);
            slot->cv.wait_until(lk, std::min(give_up, now + std::chrono::milliseconds(50)),
                                [&] { return slot->taken.has_value(); });
        }
        streamed = true;
        check_frame(*got, o, frames.size());
        if (frames.empty()) first = got->capture_time == SteadyTime{} ? clock->now() : got->capture_time;
        const SteadyTime due = first + o.interval * static_cast<std::int64_t>(frames.size() + 1);
        if (frames.size() + 1 < o.count) {
            std::lock_guard lk(slot->mu);
            slot->due = due;
            slot->armed = true;  // the sink takes the next one while on_frame runs
        }
        frames.push_back(std::move(*got));
        if (o.on_frame) o.on_frame(frames.size() - 1, frames.back());
        give_up = std::max(due, clock->now()) + o.timeout;
    }
    return frames;
}

}  // namespace seamtrack::service
