#include "vision/line_model.hpp"

namespace seamtrack::vision {

LinePairModel LinePairModel::for_geometry(const CameraGeometry& g, double y0) {
    LinePairModel m;
    m.y0 = y0;
    m.xc = g.cx;
    m.eps = g.inverse_horizon_distance(y0);
    return m;
}

// With u0 = y0 - hz = 1/eps, expanding eq 1 about y0 gives
//   A_i = c/u0 + S_i u0 + td,  B_i = S_i - c/u0^2,  K = c/u0^3,
// and x = A_i + B_i t + K t^2/(1 + eps t); A_i - u0 B_i = 2c/u0 + td is shared,
// which is what ties B_i to a_i through eps.
Eq1Params LinePairModel::to_eq1() const {
    Eq1Params p;
    const double u0 = 1.0 / eps;
    p.hz = y0 - u0;
    p.c = k * u0 * u0 * u0;
    for (int i = 0; i < 2; ++i) {
        const double B = b + eps * (a[i] - xc);
        p.S[i] = B + p.c / (u0 * u0);
    }
    p.td = a[0] - p.c / u0 - p.S[0] * u0;
    return p;
}

LinePairModel LinePairModel::from_eq1(const Eq1Params& p, double y0, double xc) {
    LinePairModel m;
    m.y0 = y0;
    m.xc = xc;
    const double u0 = y0 - p.hz;
    m.eps = 1.0 / u0;
    m.k = p.c / (u0 * u0 * u0);
    for (int i = 0; i < 2; ++i) m.a[i] = p.c / u0 + p.S[i] * u0 + p.td;
    const double B0 = p.S[0] - p.c / (u0 * u0);
    m.b = B0 - m.eps * (m.a[0] - xc);
    return m;
}

}  // namespace seamtrack::vision
