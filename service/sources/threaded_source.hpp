// What every source with one acquisition thread of its own shares (the file
// source and the GigE camera source): the thread and its stop request, the
// interruptible waits, the sink, and the stats with their delivered-frame rate.
//
// A derived class validates its configuration in start() and then calls
// start_thread(), which runs run() on the new thread; stop() requests the stop,
// wakes any wait, joins, and calls on_stopped(). Derived classes call stop() in
// their own destructor (the thread runs their run()).
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <thread>

#include "clock/clock.hpp"
#include "service/sources/frame_source.hpp"
#include "service/sources/rate_meter.hpp"

namespace seamtrack::service {

class ThreadedSource : public FrameSource {
public:
    ~ThreadedSource() override = default;
    ThreadedSource(const ThreadedSource&) = delete;
    ThreadedSource& operator=(const ThreadedSource&) = delete;

    // Idempotent; the sink is not called after it returns. A finished source
    // stays kFinished, any other becomes kStopped.
    void stop() final;
    // The stats; the rate reads 0 unless streaming with a frame in the last 2 s.
    SourceStats stats() const final;

protected:
    // `clock` stamps frames and measures rates and timeouts; the waits below are
    // on a condition variable in steady time, so it must be the steady clock.
    explicit ThreadedSource(std::shared_ptr<const Clock> clock);

    // The acquisition thread runs (started and not yet stopped).
    bool thread_running() const { return thread_.joinable(); }
    // Resets the stats to `initial` and the rate, then runs run() on a new thread
    // that hands frames to `sink`.
    void start_thread(Sink sink, SourceStats initial);
    virtual void run() = 0;
    // Last in stop(): the thread is joined and the stats say stopped.
    virtual void on_stopped() {}
    // Adds what only the source knows to a copy of the stats (mu_ held).
    virtual void complete_stats(SourceStats& /*s*/) const {}

    bool stop_requested() const { return stop_requested_.load(); }
    const std::atomic<bool>& stop_flag() const { return stop_requested_; }
    // Both false when stop was requested before the time was up.
    bool wait_until(SteadyTime t);
    bool wait_for(std::chrono::milliseconds d);

    SteadyTime now() const { return clock_->now(); }
    // Hands a frame to the sink (on the acquisition thread).
    void deliver(Frame&& f) {
        if (sink_) sink_(std::move(f));
    }

    // mu_ held: one frame delivered at `at` after `missing` lost ones; the rate starts again at `at`.
    void count_delivered(SteadyTime at, std::uint64_t missing);
    void restart_rate(SteadyTime at) { rate_.reset(at); }

    mutable std::mutex mu_;  // guards stats_, the rate, and what a derived class says it guards
    SourceStats stats_;

private:
    std::shared_ptr<const Clock> clock_;
    Sink sink_;
    std::thread thread_;
    std::atomic<bool> stop_requested_{false};  // set under wait_mu_, so a wait cannot miss it
    std::mutex wait_mu_;
    std::condition_variable wait_cv_;
    SteadyTime last_frame_time_{};  // guarded by mu_
    RateMeter rate_;                // guarded by mu_
};

}  // namespace seamtrack::service
