// The hand-off between the acquisition thread and the engine thread. A slow
// engine never backs up the camera: while the engine is busy, a new frame
// replaces the one waiting (counted as superseded), so the engine always gets
// the newest. Only when the engine is idle but has not yet woken up to take
// the waiting frame (two frames arriving back to back) is the newer frame kept
// behind it, so a burst does not cost a frame; never more than two wait.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <mutex>
#include <optional>

#include "service/sources/frame.hpp"

namespace seamtrack::service {

class LatestFrameSlot {
public:
    // engine_idle: the consumer is not processing a frame right now.
    // Returns true when a waiting frame was dropped (superseded).
    bool put(Frame&& f, bool engine_idle = false) {
        bool dropped = false;
        {
            std::lock_guard lock(mutex_);
            if (!frames_.empty() && !(engine_idle && frames_.size() == 1)) {
                // Engine idle: only the oldest of two goes. Busy: every waiting frame goes
                // (two can be waiting when the engine took a frame just after the burst).
                const std::size_t n = engine_idle ? 1 : frames_.size();
                frames_.erase(frames_.begin(), frames_.begin() + static_cast<std::ptrdiff_t>(n));
                superseded_ += n;
                dropped = true;
            }
            frames_.push_back(std::move(f));
        }
        cv_.notify_one();
        return dropped;
    }
    // The oldest waiting frame (normally the only one), waiting at most `timeout`;
    // nullopt on timeout or after close().
    std::optional<Frame> take(std::chrono::milliseconds timeout) {
        std::unique_lock lock(mutex_);
        cv_.wait_for(lock, timeout, [&] { return !frames_.empty() || closed_; });
        if (closed_ || frames_.empty()) return std::nullopt;
        std::optional<Frame> out = std::move(frames_.front());
        frames_.pop_front();
        return out;
    }
    void close() {
        {
            std::lock_guard lock(mutex_);
            closed_ = true;
        }
        cv_.notify_all();
    }
    void reopen() {
        std::lock_guard lock(mutex_);
        closed_ = false;
        frames_.clear();
    }
    std::uint64_t superseded() const {
        std::lock_guard lock(mutex_);
        return superseded_;
    }

private:
    mutable std::mutex mutex_;
    std::condition_variable cv_;
    std::deque<Frame> frames_;  // at most 2, and 2 only while the engine is idle
    std::uint64_t superseded_ = 0;
    bool closed_ = false;
};

}  // namespace seamtrack::service
