#include "service/daemon/mirrored_setup.hpp"

namespace seamtrack::service {

vision::LinePairModel mirror_model(const vision::LinePairModel& m, int width) {
    // x'(t) = W-1 - x(t) with x(t) = a + (b + eps (a - xc)) t + k t^2 / (1 + eps t):
    // a' = W-1-a, xc' = W-1-xc (so a' - xc' = -(a - xc)), b' = -b, k' = -k; y0, eps unchanged.
    const double w1 = width - 1;
    vision::LinePairModel r = m;
    r.a = {w1 - m.a[0], w1 - m.a[1]};
    r.xc = w1 - m.xc;
    r.b = -m.b;
    r.k = -m.k;
    return r;
}

vision::Measurement mirror_measurement(vision::Measurement m, int width) {
    m.model = mirror_model(m.model, width);
    m.offset_mm = {-m.offset_mm[0], -m.offset_mm[1]};
    m.heading_deg = -m.heading_deg;
    m.curvature_per_m = -m.curvature_per_m;
    return m;  // spacing_mm: the distance, positive in both; confidences and features as measured
}

}  // namespace seamtrack::service
