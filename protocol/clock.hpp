// Injectable monotonic time source for the Modbus layer (staleness, heartbeat,
// idle and byte timeouts). Production code uses SteadyClock; tests use
// FakeClock so time-based behaviour is tested without sleeping.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>

namespace protocol {

using SteadyTime = std::chrono::steady_clock::time_point;

class Clock {
public:
    virtual ~Clock() = default;
    [[nodiscard]] virtual SteadyTime now() const = 0;
};

class SteadyClock final : public Clock {
public:
    [[nodiscard]] SteadyTime now() const override { return std::chrono::steady_clock::now(); }
};

// Thread-safe manual clock: any thread may advance it while the server reads it.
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
        ns_.fetch_add(std::chrono::duration_cast<SteadyTime::duration>(d).count(),
                      std::memory_order_acq_rel);
    }

private:
    std::atomic<SteadyTime::rep> ns_;
};

}  // namespace protocol
