// The tests' one bounded wait: polls `pred` every `step` until it holds or
// `timeout` has passed (real time: for waiting on other threads and
// processes; time-based behaviour itself is tested with clock/fake_clock.hpp).
#pragma once

#include <chrono>
#include <functional>
#include <thread>

namespace seamtrack::test {

inline bool wait_until(const std::function<bool()>& pred, std::chrono::milliseconds timeout = std::chrono::seconds(3),
                       std::chrono::milliseconds step = std::chrono::milliseconds(10)) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
        if (pred()) return true;
        std::this_thread::sleep_for(step);
    }
    return pred();
}

}  // namespace seamtrack::test
