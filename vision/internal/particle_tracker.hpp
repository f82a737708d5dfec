// Particle filter over the line pair (paper eqs 14-15, Fig. 3).
//
// State per particle (eq 14 of the paper is [c, w, u, td]; here the same four
// degrees of freedom in the well-conditioned model of line_model.hpp):
//   k  bend (<-> c = k u0^3),  w  spacing a2 - a1 at y0,  u  centre (a1 + a2)/2,
//   b  shared slope term (<-> td, with k and u).
// Eq 15 is then a1 = u - w/2, a2 = u + w/2, and LinePairModel::to_eq1 gives the
// paper's c, S1, S2, td through the camera geometry.
//
// Motion: the plate's travel is transported exactly through the geometry; what it
// does not explain (the robot's lateral corrections, a path curving faster than
// the model said) is a constant-velocity term per frame in the same four
// parameters, estimated from the measurements (an alpha-beta filter), shared by
// every particle. The diffusion grows with the recent prediction error, so a
// cloud that was just surprised searches wider on the next frame.
#pragma once

#include <array>
#include <utility>
#include <vector>

#include "vision/camera_geometry.hpp"
#include "vision/internal/edge_image.hpp"
#include "vision/line_model.hpp"
#include "vision/particle_options.hpp"
#include "vision/random.hpp"

namespace seamtrack::vision {

struct TrackEstimate {
    LinePairModel model;
    double sd_u_px = 0, sd_w_px = 0;  // spread of the cloud
    double ess_share = 1;             // effective sample size / N after weighting
    double best_log_lik = 0;          // best particle's ln(1+L1) + ln(1+L2) (no prior)
};

// Eq 11 at the 1/2 level as a lookup image: each edge pixel's weight spread by S(D)
// along its row, so a particle's likelihood is one lookup per row and line.
class LikelihoodMap {
public:
    // row_step: pair_score reads level rows 1, 1 + row_step, ...
    void build(const EdgeImage& e, const LinePairModel& shape, int full_width, int full_height, float amp_cap,
               int row_step = 2);
    // Eq 11 of each line of `m`: the map summed along the line, on build()'s rows.
    std::array<double, 2> pair_score(const LinePairModel& m) const;

private:
    std::vector<float> map_;
    std::vector<int> row_l_;     // the level rows pair_score reads
    std::vector<double> row_y_;  // their full-resolution y
    std::vector<std::pair<int, int>> dirty_;  // per row, the columns written since the map was zero
    int w_ = 0, h_ = 0;
    double scale_ = 0.5;
};

class ParticleTracker {
public:
    explicit ParticleTracker(const ParticleOptions& opt = {}) : opt_(opt) {}

    // A fresh track around `m`, without velocity; `surprise_px`: how far off the last
    // prediction was (a track restarted after losing the lines searches wide at first).
    void init(const LinePairModel& m, double image_height, Rng& rng, double surprise_px = 0);
    // Motion model: the plate moves `travel_mm` under the camera; the mean model is
    // transported exactly through the geometry, then moved by the velocity; every particle
    // by the same change, plus diffusion (wider after a surprise).
    void predict(const CameraGeometry& cam, double travel_mm, Rng& rng);
    // Observation (eq 11 + the spacing prior of eq 10), weight normalisation, estimate, resampling.
    TrackEstimate update(const LikelihoodMap& map, double mu_px, double sigma_px, Rng& rng);
    // This frame's measurement of the pair: updates the velocity and the recent error from
    // its difference to the prediction, and moves the cloud onto it.
    void observe(const LinePairModel& m);
    // No measurement this frame (held on the motion model, or nothing seen): the cloud
    // moves to `m` without teaching the velocity, which decays. With `sure_line` (0 or 1) the
    // frame is partly seen: that line's move from the prediction is the pair's lateral move
    // (both lines move together sideways), and teaches the lateral velocity and the recent
    // error as observe() would; the rest of the motion decays.
    void coast(const LinePairModel& m, int sure_line = -1);
    // Moves the cloud so that its mean is `m` (no change to the motion state).
    void recentre(const LinePairModel& m);
    bool initialised() const { return !p_.empty(); }
    const LinePairModel& mean() const { return mean_; }
    // This frame's prediction (after predict(), before the measurement).
    const LinePairModel& prediction() const { return predicted_; }
    // Largest displacement of a line between rows 0..h of the velocity and of the recent
    // prediction error, px per frame.
    double speed_px() const { return reach(vel_); }
    double surprise_px() const { return reach(surprise_); }
    // Larger spread (1 sigma) of u and w in the predicted cloud, px.
    double predicted_spread_px() const { return pred_spread_; }
    // The filter's whole state (particles, weights, motion state), flattened, for
    // TrackingEngine::save_state(); restore() refuses a vector that save() did not make
    // (returns false and changes nothing).
    std::vector<double> save() const;
    bool restore(const std::vector<double>& v);

private:
    struct P { double k, w, u, b; };
    LinePairModel to_model(const P& p) const;
    P from_model(const LinePairModel& m) const;
    double reach(const P& d) const;  // max |x change| over the image height for a parameter change d
    ParticleOptions opt_;
    std::vector<P> p_, tmp_;
    std::vector<double> logw_, w_;
    LinePairModel mean_, predicted_;
    P vel_{0, 0, 0, 0}, surprise_{0, 0, 0, 0};
    double h2_ = 240;
    double pred_spread_ = 0;
};

}  // namespace seamtrack::vision
