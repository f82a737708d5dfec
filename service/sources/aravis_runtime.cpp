#include "service/sources/aravis_runtime.hpp"

#include <arv.h>

#include <condition_variable>
#include <mutex>
#include <thread>
#include <utility>

namespace seamtrack::service {
namespace {

struct Runtime {
    std::mutex mu;
    std::condition_variable cv;
    int users = 0;
    bool shutdown_requested = false;
    bool shutdown_done = false;
    int pending = 0;  // reaper jobs not finished

    void shutdown_locked() {
        if (!shutdown_done && shutdown_requested && users == 0 && pending == 0) {
            arv_shutdown();
            shutdown_done = true;
        }
    }
};

Runtime& rt() {
    static Runtime* r = new Runtime;  // never destroyed: usable from atexit and late threads
    return *r;
}

void run_job(std::function<void()> job) {
    job();
    job = nullptr;
    Runtime& r = rt();
    std::lock_guard lk(r.mu);
    --r.pending;
    --r.users;
    r.shutdown_locked();
    r.cv.notify_all();
}

}  // namespace

void aravis_runtime_acquire() {
    std::lock_guard lk(rt().mu);
    ++rt().users;
}

void aravis_runtime_release() {
    std::lock_guard lk(rt().mu);
    if (rt().users > 0) --rt().users;
    rt().shutdown_locked();
}

void aravis_reap_async(std::function<void()> job) {
    Runtime& r = rt();
    std::lock_guard lk(r.mu);
    ++r.users;
    ++r.pending;
    std::thread(run_job, std::move(job)).detach();  // one thread per dead camera
}

void aravis_shutdown_at_exit(std::chrono::milliseconds max_wait) {
    Runtime& r = rt();
    std::unique_lock lk(r.mu);
    const bool drained = r.cv.wait_for(lk, max_wait, [&] { return r.pending == 0; });
    if (!drained) return;  // still releasing a dead camera: skip arv_shutdown()
    r.shutdown_requested = true;
    r.shutdown_locked();
}

}  // namespace seamtrack::service
