// Process-wide Aravis lifetime: sources register while they use Aravis, and
// arv_shutdown() runs once, after the last one is gone.
#pragma once

#include <chrono>
#include <functional>

namespace seamtrack::service {

// Called by every Aravis-using source on start()/stop() (refcount).
void aravis_runtime_acquire();
void aravis_runtime_release();

// Runs `job` on its own detached background thread. Used to release the
// Aravis objects of a camera that stopped answering: every GVCP command to it
// (AcquisitionStop, releasing control, ...) waits out Aravis' fixed retries,
// about 12 s in all, which must not block a grab thread or stop().
// A pending job counts as an Aravis user.
void aravis_reap_async(std::function<void()> job);

// Call once at the end of main (after every source is destroyed): waits up to
// `max_wait` for pending reaper jobs, then runs arv_shutdown() if no source is
// alive (else as soon as the last one is released). If jobs are still pending
// after `max_wait`, arv_shutdown() is skipped (the process is exiting anyway).
// Idempotent. Further Aravis use after it is not supported.
void aravis_shutdown_at_exit(std::chrono::milliseconds max_wait = std::chrono::milliseconds(2000));

}  // namespace seamtrack::service
