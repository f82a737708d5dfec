// Fault injection for seamtrackd_stall_test_bin only (never linked into the
// shipped seamtrackd): SEAMTRACK_TEST_ENGINE_STALL=AFTER_MS:FOR_MS makes the
// engine thread hang for FOR_MS on a frame AFTER_MS after start.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <optional>

#include <spdlog/spdlog.h>

#include "service/daemon/daemon.hpp"
#include "service/seamtrackd_loop_hook.hpp"

namespace seamtrack::service {

namespace {

class EngineStallHook final : public MainLoopHook {
public:
    EngineStallHook(std::chrono::steady_clock::time_point at, std::chrono::milliseconds stall)
        : stall_at_(at), stall_(stall) {}

    // Checked every 50 ms, so the stall starts on time.
    std::chrono::milliseconds max_wait() const override { return std::chrono::milliseconds(50); }

    void on_tick(Daemon& daemon) override {
        if (!stall_at_ || std::chrono::steady_clock::now() < *stall_at_) return;
        spdlog::warn("test fault injection: the engine stalls for {} ms", stall_.count());
        daemon.pipeline().inject_engine_stall(stall_);
        stall_at_.reset();
    }

private:
    std::optional<std::chrono::steady_clock::time_point> stall_at_;
    std::chrono::milliseconds stall_;
};

}  // namespace

std::unique_ptr<MainLoopHook> make_main_loop_hook() {
    const char* inj = std::getenv("SEAMTRACK_TEST_ENGINE_STALL");
    if (inj == nullptr) return nullptr;
    long after_ms = 0, stall_ms = 0;
    if (std::sscanf(inj, "%ld:%ld", &after_ms, &stall_ms) != 2 || after_ms < 0 || stall_ms <= 0) return nullptr;
    spdlog::warn("test fault injection armed: engine stall of {} ms after {} ms", stall_ms, after_ms);
    return std::make_unique<EngineStallHook>(std::chrono::steady_clock::now() + std::chrono::milliseconds(after_ms),
                                             std::chrono::milliseconds(stall_ms));
}

}  // namespace seamtrack::service
