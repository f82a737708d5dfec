#include "service/eval/plate_score.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "service/eval/scorer.hpp"

namespace seamtrack::eval {

PlateScore score_plate(const PlateTruthTable& truth, const std::map<std::int64_t, PlateTruthRow>& measured) {
    std::vector<double> head, curv, groove, cal;
    for (const auto& [frame, m] : measured) {
        const auto it = truth.frames.find(frame);
        if (it == truth.frames.end()) continue;
        const PlateTruthRow& t = it->second;
        const double eh = std::abs(m.heading_deg - t.heading_deg);
        const double ec = std::abs(m.curvature_per_m - t.curvature_per_m);
        const double eg = std::abs(m.offset_mm[1] - t.offset_mm[1]);
        const double ek = std::abs(m.offset_mm[0] - t.offset_mm[0]);
        if (!std::isfinite(eh) || !std::isfinite(ec) || !std::isfinite(eg) || !std::isfinite(ek)) continue;
        head.push_back(eh);
        curv.push_back(ec);
        groove.push_back(eg);
        cal.push_back(ek);
    }
    PlateScore s;
    s.frames = static_cast<int>(head.size());
    const double inf = std::numeric_limits<double>::infinity();
    auto mx = [&](const std::vector<double>& v) { return v.empty() ? inf : *std::max_element(v.begin(), v.end()); };
    s.heading_err_deg_p50 = percentile(head, 0.5);
    s.heading_err_deg_p95 = percentile(head, 0.95);
    s.heading_err_deg_max = mx(head);
    s.curvature_err_per_m_p50 = percentile(curv, 0.5);
    s.curvature_err_per_m_p95 = percentile(curv, 0.95);
    s.curvature_err_per_m_max = mx(curv);
    s.groove_err_mm_p50 = percentile(groove, 0.5);
    s.groove_err_mm_p95 = percentile(groove, 0.95);
    s.calibration_err_mm_p50 = percentile(cal, 0.5);
    s.calibration_err_mm_p95 = percentile(cal, 0.95);
    return s;
}

nlohmann::json to_json(const PlateScore& s) {
    return {{"frames", s.frames},
            {"heading_err_deg_p50", finite_or_null(s.heading_err_deg_p50)},
            {"heading_err_deg_p95", finite_or_null(s.heading_err_deg_p95)},
            {"heading_err_deg_max", finite_or_null(s.heading_err_deg_max)},
            {"curvature_err_per_m_p50", finite_or_null(s.curvature_err_per_m_p50)},
            {"curvature_err_per_m_p95", finite_or_null(s.curvature_err_per_m_p95)},
            {"curvature_err_per_m_max", finite_or_null(s.curvature_err_per_m_max)},
            {"groove_err_mm_p50", finite_or_null(s.groove_err_mm_p50)},
            {"groove_err_mm_p95", finite_or_null(s.groove_err_mm_p95)},
            {"calibration_err_mm_p50", finite_or_null(s.calibration_err_mm_p50)},
            {"calibration_err_mm_p95", finite_or_null(s.calibration_err_mm_p95)}};
}

}  // namespace seamtrack::eval
