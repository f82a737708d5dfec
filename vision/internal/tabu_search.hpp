// Tabu search over a 2-D box (the MAP search for the two line offsets).
// Random neighbourhood around the current point, move to its best member even
// when worse (escapes local maxima), a FIFO tabu list of visited points, and a
// variable step (eq 13): the step shrinks after non-improving iterations and
// the search stops on an iteration cap or when the step has converged.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include "vision/random.hpp"

namespace seamtrack::vision {

struct TabuOptions {
    int max_iterations = 60;
    int neighbours = 12;          // random candidates per iteration
    int tabu_length = 16;         // FIFO length of the tabu list
    double tabu_radius = 0.5;     // a candidate this close to a tabu point is refused (units of the box)
    double step0 = 8.0;           // initial step (half-width of the neighbourhood)
    double min_step = 0.25;       // convergence: stop when the step falls below
    double shrink = 0.7;          // step *= shrink after `patience` non-improving iterations
    int patience = 3;
    bool return_to_best = true;   // after a shrink, continue from the best point
};

struct TabuResult {
    std::array<double, 2> best{0, 0};
    double best_value = -INFINITY;
    int iterations = 0;
    int evaluations = 0;
};

template <class Objective>
TabuResult tabu_maximize(Objective&& f, std::array<double, 2> start, std::array<double, 2> lo,
                         std::array<double, 2> hi, const TabuOptions& opt, Rng& rng,
                         std::vector<std::array<double, 2>>& tabu /* scratch, reused */) {
    // std::fmin(hi, std::fmax(lo, p)) without the two library calls per coordinate: the
    // same value for every non-NaN p (the points here never are), but for zeros of the
    // other sign than a bound at exactly 0.
    auto clampv = [&](std::array<double, 2> p) {
        for (int i = 0; i < 2; ++i) {
            const double m = p[i] < lo[i] ? lo[i] : p[i];
            p[i] = hi[i] < m ? hi[i] : m;
        }
        return p;
    };
    constexpr int kBatch = 16;
    TabuResult r;
    std::array<double, 2> cur = clampv(start);
    double cur_v = f(cur);
    r.evaluations = 1;
    r.best = cur;
    r.best_value = cur_v;
    tabu.clear();
    double step = opt.step0;
    int since_improve = 0;
    size_t tabu_head = 0;
    for (r.iterations = 0; r.iterations < opt.max_iterations && step >= opt.min_step; ++r.iterations) {
        // Tabu list as a ring buffer.
        if (static_cast<int>(tabu.size()) < opt.tabu_length) tabu.push_back(cur);
        else { tabu[tabu_head] = cur; tabu_head = (tabu_head + 1) % tabu.size(); }
        std::array<double, 2> nb_best = cur;
        double nb_v = -INFINITY;
        const double tr2 = opt.tabu_radius * opt.tabu_radius * step * step / (opt.step0 * opt.step0);
        // The neighbourhood in batches: draw and evaluate a batch (independent evaluations,
        // no branch on their values between them), then choose from it in draw order. The
        // same draws, values and choice as choosing after each evaluation (f is pure).
        for (int n0 = 0; n0 < opt.neighbours; n0 += kBatch) {
            const int nb = std::min(kBatch, opt.neighbours - n0);
            std::array<double, 2> cs[kBatch];
            double vs[kBatch];
            for (int n = 0; n < nb; ++n) {
                const double d0 = rng.uniform(-step, step);
                const double d1 = rng.uniform(-step, step);
                cs[n] = clampv({cur[0] + d0, cur[1] + d1});
            }
            for (int n = 0; n < nb; ++n) vs[n] = f(cs[n]);
            r.evaluations += nb;
            for (int n = 0; n < nb; ++n) {
                const std::array<double, 2>& c = cs[n];
                const double v = vs[n];
                // Only a candidate that would be taken needs the tabu test (the same choice as
                // testing every candidate first).
                if (!(v > nb_v)) continue;
                // Aspiration: a tabu point is still taken when it beats the best so far.
                if (v <= r.best_value) {
                    bool is_tabu = false;
                    for (const auto& t : tabu) {
                        const double e0 = c[0] - t[0], e1 = c[1] - t[1];
                        if (e0 * e0 + e1 * e1 < tr2) { is_tabu = true; break; }
                    }
                    if (is_tabu) continue;
                }
                nb_v = v;
                nb_best = c;
            }
        }
        if (nb_v == -INFINITY) { step *= opt.shrink; continue; }
        cur = nb_best;
        cur_v = nb_v;
        if (cur_v > r.best_value) {
            r.best_value = cur_v;
            r.best = cur;
            since_improve = 0;
        } else if (++since_improve >= opt.patience) {
            step *= opt.shrink;  // eq 13: a variable step, narrowing as the search stalls
            since_improve = 0;
            if (opt.return_to_best) cur = r.best;  // intensify around the best so far
        }
    }
    return r;
}

}  // namespace seamtrack::vision
