#include "vision/confidence_model.hpp"

#include <algorithm>
#include <cmath>

namespace seamtrack::vision {

const ConfidenceModel& fitted_confidence_model() {
    static const ConfidenceModel kModel{
#include "vision/confidence_coefficients.inc"
    };
    return kModel;
}

double logistic_probability(const ConfidenceFeatures& f, const LogisticModel& model) {
    double z = model.bias;
    for (int i = 0; i < kConfidenceFeatures; ++i) z += model.weight[i] * f[i];
    if (!std::isfinite(z)) return 0.0;
    return 1.0 / (1.0 + std::exp(-z));
}

bool gate_asserts(const ConfidenceFeatures& f) { return f[kGateFeature] >= kGateAsserts; }

double gate_score(const ConfidenceFeatures& f) {
    const double z = 8.0 * (f[kGateFeature] - kGateAsserts);
    return std::isfinite(z) ? 1.0 / (1.0 + std::exp(-z)) : 0.0;
}

double calibrated_confidence(const ConfidenceFeatures& f, const ConfidenceModel& model) {
    if (gate_asserts(f)) return logistic_probability(f, model.asserted);
    return std::min(logistic_probability(f, model.withheld), kWithheldMax);
}

}  // namespace seamtrack::vision
