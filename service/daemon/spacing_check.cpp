#include "service/daemon/spacing_check.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

namespace seamtrack::service {

void SpacingCheck::reset() {
    window_.clear();
    state_ = {};
}

void SpacingCheck::add(double measured_mm, double expected_mm) {
    if (!std::isfinite(measured_mm) || !std::isfinite(expected_mm) || expected_mm <= 0) return;
    if (expected_mm != state_.expected_mm) reset();
    state_.expected_mm = expected_mm;
    window_.push_back(measured_mm);
    while (window_.size() > std::max<std::size_t>(1, cfg_.frames)) window_.pop_front();
    state_.frames = window_.size();
    if (window_.size() < cfg_.frames) return;  // not judged before the window is full
    std::vector<double> v(window_.begin(), window_.end());
    const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
    std::nth_element(v.begin(), mid, v.end());
    double median = *mid;
    if (v.size() % 2 == 0) median = 0.5 * (median + *std::max_element(v.begin(), mid));
    state_.measured_mm = median;
    state_.ratio = median / expected_mm;
    state_.mismatch = std::abs(state_.ratio - 1.0) > cfg_.share;
}

}  // namespace seamtrack::service
