// The spacing self-check (issue 14, point 3b): while the engine tracks steadily,
// the measured line spacing is compared with the spacing prior it was given. The
// prior comes from the plant's drawing; a lasting difference means the camera's
// calibration (focal length, height above the plate) no longer matches the
// installation, or the plate is not the one the job says: every mm figure the PLC
// steers by is then scaled wrongly. One odd frame must not raise it, so the
// statistic is the median of the last `frames` valid, confident tracked frames,
// and the warning is only judged once that window is full.
#pragma once

#include <cstddef>
#include <deque>

namespace seamtrack::service {

struct SpacingCheckConfig {
    double share = 0.1;       // |median / expected - 1| above this = mismatch
    std::size_t frames = 30;  // valid, confident tracked frames in the window
};

struct SpacingCheckState {
    bool mismatch = false;
    double measured_mm = 0;  // median of the window (0 until it is full)
    double expected_mm = 0;  // the prior the window was measured against
    double ratio = 0;        // measured / expected (0 until the window is full)
    std::size_t frames = 0;  // samples in the window
};

// Pure: no clock, no thread. The pipeline's engine thread owns one.
class SpacingCheck {
public:
    explicit SpacingCheck(SpacingCheckConfig cfg = {}) : cfg_(cfg) {}

    // Forget the window (the prior changed, a new job, a re-detect).
    void reset();
    // One valid, confident tracked frame's measured spacing against the prior in force.
    // A different prior than the window's starts a new window.
    void add(double measured_mm, double expected_mm);
    const SpacingCheckState& state() const { return state_; }

private:
    SpacingCheckConfig cfg_;
    std::deque<double> window_;
    SpacingCheckState state_;
};

}  // namespace seamtrack::service
