// The hand-off between the acquisition thread and the engine thread: one slot
// holding the newest frame. A slow engine never backs up the camera; a frame
// the engine had no time for is replaced by a newer one and counted.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <optional>

#include "service/sources/frame.hpp"

namespace seamtrack::service {

class LatestFrameSlot {
public:
    // Returns true when an unconsumed frame was replaced (superseded).
    bool put(Frame&& f) {
        bool replaced;
        {
            std::lock_guard lock(mutex_);
            replaced = frame_.has_value();
            if (replaced) ++superseded_;
            frame_ = std::move(f);
        }
        cv_.notify_one();
        return replaced;
    }
    // The newest frame, waiting at most `timeout`; nullopt on timeout or after close().
    std::optional<Frame> take(std::chrono::milliseconds timeout) {
        std::unique_lock lock(mutex_);
        cv_.wait_for(lock, timeout, [&] { return frame_.has_value() || closed_; });
        if (closed_ || !frame_) return std::nullopt;
        std::optional<Frame> out = std::move(frame_);
        frame_.reset();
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
        frame_.reset();
    }
    std::uint64_t superseded() const {
        std::lock_guard lock(mutex_);
        return superseded_;
    }

private:
    mutable std::mutex mutex_;
    std::condition_variable cv_;
    std::optional<Frame> frame_;
    std::uint64_t superseded_ = 0;
    bool closed_ = false;
};

}  // namespace seamtrack::service
