#include "service/sources/threaded_source.hpp"

#include <utility>

namespace seamtrack::service {

ThreadedSource::ThreadedSource(std::shared_ptr<const Clock> clock) : clock_(std::move(clock)) {}

void ThreadedSource::start_thread(Sink sink, SourceStats initial) {
    sink_ = std::move(sink);
    {
        std::lock_guard lk(wait_mu_);
        stop_requested_ = false;
    }
    {
        std::lock_guard lk(mu_);
        stats_ = std::move(initial);
        rate_.reset(now());
    }
    thread_ = std::thread([this] { run(); });
}

void ThreadedSource::stop() {
    if (!thread_.joinable()) return;
    {
        std::lock_guard lk(wait_mu_);
        stop_requested_ = true;
    }
    wait_cv_.notify_all();
    thread_.join();
    sink_ = nullptr;
    {
        std::lock_guard lk(mu_);
        if (stats_.state != SourceState::kFinished) stats_.state = SourceState::kStopped;
        stats_.connected = false;
        stats_.frame_rate_hz = 0;
    }
    on_stopped();
}

SourceStats ThreadedSource::stats() const {
    std::lock_guard lk(mu_);
    SourceStats s = stats_;
    complete_stats(s);
    // A rate that is no longer being refreshed decays to 0.
    if (s.state != SourceState::kStreaming || now() - last_frame_time_ > std::chrono::seconds(2)) s.frame_rate_hz = 0;
    return s;
}

bool ThreadedSource::wait_until(SteadyTime t) {
    std::unique_lock lk(wait_mu_);
    return !wait_cv_.wait_until(lk, t, [this] { return stop_requested_.load(); });
}

bool ThreadedSource::wait_for(std::chrono::milliseconds d) {
    std::unique_lock lk(wait_mu_);
    return !wait_cv_.wait_for(lk, d, [this] { return stop_requested_.load(); });
}

void ThreadedSource::count_delivered(SteadyTime at, std::uint64_t missing) {
    ++stats_.frames_delivered;
    stats_.missing_frames += missing;
    last_frame_time_ = at;
    if (const auto hz = rate_.tick(at)) stats_.frame_rate_hz = *hz;
}

}  // namespace seamtrack::service
