// A link-time seam in seamtrackd's main loop, for test builds only. The shipped
// seamtrackd links seamtrackd_no_loop_hook.cpp (no hook: nothing is injected,
// no test-only setting is read); the test-only executable seamtrackd_stall_test_bin
// links tests/integration/stall_injection/engine_stall_hook.cpp instead, which
// makes the engine hang on schedule (tests/integration/seamtrackd_watchdog_test.cpp).
#pragma once

#include <chrono>
#include <memory>

namespace seamtrack::service {

class Daemon;

class MainLoopHook {
public:
    virtual ~MainLoopHook() = default;
    // The main loop waits for a signal at most this long between calls to on_tick().
    virtual std::chrono::milliseconds max_wait() const = 0;
    // Called from the main loop (the main thread) after each wait, the daemon running.
    virtual void on_tick(Daemon& daemon) = 0;
};

// Called once after the daemon started; nullptr = no hook (the production binary).
std::unique_ptr<MainLoopHook> make_main_loop_hook();

}  // namespace seamtrack::service
