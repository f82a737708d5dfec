#include "service/eval/scorer.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>
#include <string>
#include <unordered_map>

namespace seamtrack::eval {

namespace {
constexpr double kInfinity = std::numeric_limits<double>::infinity();
}  // namespace

// Non-finite -> null, as JSON has no Infinity.
nlohmann::json finite_or_null(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

double percentile(std::vector<double> v, double q) {
    if (v.empty()) return kInfinity;
    std::sort(v.begin(), v.end());
    const auto n = v.size();
    const auto i = static_cast<std::size_t>(q * static_cast<double>(n));  // int() truncation
    return v[std::min(n - 1, i)];
}

Score score(const SeamTable& truth, const SeamTable& pred, int width, double mm_per_px_at_ref,
            const ScoreOptions& opt) {
    Score s;
    const double w = static_cast<double>(width);
    s.tol_px = opt.tol_px ? *opt.tol_px : 2.0 * std::max(1.0, w / 768.0);

    std::set<std::int64_t> frames;
    for (const auto& kv : truth.entries) frames.insert(kv.first.first);
    if (frames.empty()) throw DatasetError("truth: no frames to score");
    s.frames = static_cast<int>(frames.size());

    // score.py matches columns by name: truth column c -> prediction column index.
    std::unordered_map<std::string, std::size_t> pcol;
    for (std::size_t i = 0; i < pred.columns.size(); ++i) pcol[pred.columns[i]] = i;
    std::vector<long> tmap(truth.columns.size(), -1);
    for (std::size_t i = 0; i < truth.columns.size(); ++i)
        if (auto it = pcol.find(truth.columns[i]); it != pcol.end()) tmap[i] = static_cast<long>(it->second);

    int ok_both = 0, ok_g = 0, ok_c = 0, asserted = 0, conf_wrong = 0;
    std::vector<double> errs[2];
    for (const std::int64_t fr : frames) {
        bool good[2] = {false, false};
        bool wrong_any = false;
        double conf_min = 1.0;
        std::array<double, 2> fe{kInfinity, kInfinity};
        for (int line = 0; line < 2; ++line) {
            auto tit = truth.entries.find({fr, line});
            if (tit == truth.entries.end())
                throw DatasetError("truth: frame " + std::to_string(fr) + " lacks line " +
                                   std::string(kLineNames[static_cast<std::size_t>(line)]));
            const auto& t = tit->second.x;
            auto pit = pred.entries.find({fr, line});
            const SeamEntry* p = pit == pred.entries.end() ? nullptr : &pit->second;
            const double conf = p ? p->confidence : 0.0;
            conf_min = std::min(conf_min, conf);  // same NaN behaviour as Python's min()
            double sum = 0.0;  // sequential, in truth column order, like sum(d)
            std::size_t nd = 0, n_vis = 0;
            for (std::size_t c = 0; c < t.size(); ++c) {
                const double tv = t[c];
                const bool vis = !std::isnan(tv) && 0 <= tv && tv < w;
                if (!vis) continue;
                ++n_vis;
                if (!p || tmap[c] < 0 || static_cast<std::size_t>(tmap[c]) >= p->x.size()) continue;
                const double pv = p->x[static_cast<std::size_t>(tmap[c])];
                if (std::isnan(pv)) continue;
                sum += std::fabs(pv - tv);
                ++nd;
            }
            const double e = (nd > 0 && static_cast<double>(nd) >= 0.8 * static_cast<double>(n_vis))
                                 ? sum / static_cast<double>(nd)
                                 : kInfinity;
            fe[static_cast<std::size_t>(line)] = e;
            errs[line].push_back(e);
            good[line] = e <= s.tol_px;
            wrong_any |= !good[line];
        }
        s.err.push_back(fe);
        ok_c += good[0];
        ok_g += good[1];
        ok_both += good[0] && good[1];
        if (conf_min >= opt.conf) {
            ++asserted;
            conf_wrong += wrong_any;
        }
    }
    const double n = s.frames;
    s.acc_both = ok_both / n;
    s.acc_groove = ok_g / n;
    s.acc_calibration = ok_c / n;
    s.asserted = asserted / n;
    s.confident_wrong = conf_wrong / n;
    s.groove_err_px_p50 = percentile(errs[1], 0.5);
    s.groove_err_px_p95 = percentile(errs[1], 0.95);
    s.cal_err_px_p50 = percentile(errs[0], 0.5);
    s.cal_err_px_p95 = percentile(errs[0], 0.95);
    s.groove_err_mm_p95 = s.groove_err_px_p95 * mm_per_px_at_ref;
    return s;
}

nlohmann::json to_json(const Score& s) {
    nlohmann::json j;
    j["frames"] = s.frames;
    j["tol_px"] = finite_or_null(s.tol_px);
    j["acc_both"] = finite_or_null(s.acc_both);
    j["acc_groove"] = finite_or_null(s.acc_groove);
    j["acc_calibration"] = finite_or_null(s.acc_calibration);
    j["asserted"] = finite_or_null(s.asserted);
    j["confident_wrong"] = finite_or_null(s.confident_wrong);
    j["groove_err_px_p50"] = finite_or_null(s.groove_err_px_p50);
    j["groove_err_px_p95"] = finite_or_null(s.groove_err_px_p95);
    j["cal_err_px_p50"] = finite_or_null(s.cal_err_px_p50);
    j["cal_err_px_p95"] = finite_or_null(s.cal_err_px_p95);
    j["groove_err_mm_p95"] = finite_or_null(s.groove_err_mm_p95);
    return j;
}

}  // namespace seamtrack::eval
