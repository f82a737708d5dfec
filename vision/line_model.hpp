// The hyperbola-pair line model (paper eq 1) in a well-conditioned form.
//
// Eq 1:  x = c / (y - hz) + S_i (y - hz) + td,  c and td shared, S_i per line.
// Here, with a reference row y0, t = y - y0, eps = 1 / (y0 - hz) and a fixed
// reference column xc:
//     x_i(t) = a_i + (b + eps (a_i - xc)) t + k t^2 / (1 + eps t)
// a_i is where line i crosses row y0; b and k are shared slope and bend.
// It is exactly eq 1 when eps != 0 (see docs/algorithm.md for the mapping) and
// stays finite for a camera looking straight down (eps = 0: x = a_i + b t + k t^2).
#pragma once

#include <array>
#include <cstddef>

#include "vision/camera_geometry.hpp"

namespace seamtrack::vision {

enum LineId { kCalibration = 0, kGroove = 1 };

struct Eq1Params {
    double hz = 0, c = 0, td = 0;
    std::array<double, 2> S{0, 0};
};

struct LinePairModel {
    double y0 = 0;   // reference row
    double xc = 0;   // reference column
    double eps = 0;  // 1 / (y0 - hz)
    std::array<double, 2> a{0, 0};  // crossing of row y0 per line
    double b = 0;    // shared slope term (px per px)
    double k = 0;    // shared bend term (px per px^2)

    static LinePairModel for_geometry(const CameraGeometry& g, double y0);

    double x(int line, double y) const {
        const double t = y - y0;
        return a[line] + (b + eps * (a[line] - xc)) * t + k * t * t / (1.0 + eps * t);
    }
    // dx/dy of line i at row y.
    double slope(int line, double y) const {
        const double t = y - y0;
        const double d = 1.0 + eps * t;
        return b + eps * (a[line] - xc) + k * t * (2.0 + eps * t) / (d * d);
    }
    // The model is linear in (a0, a1, b - eps*xc, k*bend_scale): x_i(t) = row . params.
    // Every fit of the four parameters uses this row; bend_scale (e.g. (h/2)^2) keeps
    // the bend parameter of the same order as the others.
    std::array<double, 4> design_row(int line, double t, double bend_scale) const {
        const double d = 1.0 + eps * t;
        return {line == 0 ? d : 0.0, line == 1 ? d : 0.0, t, t * t / d / bend_scale};
    }
    // Offset a that a line through (x, y) would have with this model's b, k.
    double offset_through(double x, double y) const {
        const double t = y - y0;
        const double d = 1.0 + eps * t;
        return (x - (b - eps * xc) * t - k * t * t / d) / d;
    }
    // The S-free ARHT identity: eps*x - slope*(1+eps t) = eps*xc - b - 2 k t/(1+eps t).
    // Eq 1 with eps != 0 only.
    Eq1Params to_eq1() const;
    static LinePairModel from_eq1(const Eq1Params& p, double y0, double xc);

    // Every member as doubles in one fixed order (y0, xc, eps, a0, a1, b, k), for saved
    // engine state that must come back bit for bit; from_flat() reads kFlatSize of them.
    static constexpr std::size_t kFlatSize = 7;
    std::array<double, kFlatSize> flat() const { return {y0, xc, eps, a[0], a[1], b, k}; }
    static LinePairModel from_flat(const double* d) {
        LinePairModel m;
        m.y0 = d[0];
        m.xc = d[1];
        m.eps = d[2];
        m.a = {d[3], d[4]};
        m.b = d[5];
        m.k = d[6];
        return m;
    }
};

}  // namespace seamtrack::vision
