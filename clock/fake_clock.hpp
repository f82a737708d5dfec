// Thread-safe manual clock for tests: any thread may advance it while others
// read it. Starts an hour after the epoch, so no reading is ever the
// "no time" value SteadyTime{}.
#pragma once

#include <atomic>
#include <chrono>

#include "clock/clock.hpp"

namespace seamtrack {

class FakeClock final : public Clock {
public:
    explicit FakeClock(SteadyTime start = SteadyTime{} + std::chrono::hours(1))
        : ns_(start.time_since_epoch().count()) {}

    [[nodiscard]] SteadyTime now() const override {
        return SteadyTime{SteadyTime::duration{ns_.load(std::memory_order_acquire)}};
    }
    void set(SteadyTime t) { ns_.store(t.time_since_epoch().count(), std::memory_order_release); }
    template <class Rep, class Period>
    void advance(std::chrono::duration<Rep, Period> d) {
        ns_.fetch_add(std::chrono::duration_cast<SteadyTime::duration>(d).count(), std::memory_order_acq_rel);
    }

private:
    std::atomic<SteadyTime::rep> ns_;
};

}  // namespace seamtrack
