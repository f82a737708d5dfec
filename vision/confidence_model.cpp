#include "vision/confidence_model.hpp"

#include <cmath>

namespace seamtrack::vision {

const ConfidenceModel& fitted_confidence_model() {
    static const ConfidenceModel kModel{
#include "vision/confidence_coefficients.inc"
    };
    return kModel;
}

double calibrated_confidence(const ConfidenceFeatures& f, const ConfidenceModel& model) {
    double z = model.bias;
    for (int i = 0; i < kConfidenceFeatures; ++i) z += model.weight[i] * f[i];
    if (!std::isfinite(z)) return 0.0;
    return 1.0 / (1.0 + std::exp(-z));
}

}  // namespace seamtrack::vision
