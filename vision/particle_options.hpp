// The particle filter's options (vision/internal/particle_tracker.hpp), public
// because TrackingConfig carries them.
#pragma once

namespace seamtrack::vision {

struct ParticleOptions {
    int particles = 96;
    // The particles' score (eq 11) reads every this-many-th row of the 1/2 level.
    int score_row_step = 4;
    // Initial spread around a detection and per-frame diffusion (1 sigma) of a steady track.
    double init_u_px = 1.5, init_w_px = 1.0, init_b = 0.004, init_bend_px = 1.0;
    double diff_u_px = 0.8, diff_w_px = 0.3, diff_b = 0.002, diff_bend_px = 0.4;
    double temperature = 1.0;     // weights = exp(score / T)
    double resample_ess = 0.5;    // resample when ESS < this share of N (systematic)
    // Constant-velocity motion: velocity += velocity_gain * (measured - predicted).
    double velocity_gain = 0.7;
    double velocity_decay = 0.7;  // per frame without a measurement
    // On a frame seen through one line only (the other unsure), the lateral velocity still
    // learns that line's move with this gain (ParticleTracker::coast); 0: it only decays.
    double partial_velocity_gain = 0.7;
    // The lines are parallel on the plate: their spacing in the image changes only with the
    // heading and the perspective, by at most this share per frame (the spacing's velocity is
    // capped there). An innovation of over 3 times that in the spacing is a measurement on
    // another edge, not motion, and teaches no velocity at all.
    double max_spacing_rate = 0.01;
    // Extra diffusion per px of recent prediction error (smoothed |innovation|, per parameter).
    double diffusion_gain = 0.6;
    double surprise_smoothing = 0.5;  // EMA weight of this frame's |innovation|
};

}  // namespace seamtrack::vision
