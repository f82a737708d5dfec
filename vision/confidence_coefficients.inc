// Hand-set, not fitted: p = 1 / (1 + exp(-8 (gate - 0.5))), the hand-set gate of
// docs/algorithm.md section 8 put through a logistic that keeps its decision at 0.5.
// `seamtrack sweep --fit-confidence FILE` fits all ten weights (test-set ECE 0.027
// detect / 0.030 track, against ~0.09 / 0.06 for this one), but on the sweep's CI
// subset that fit asserts far more wrong frames (confident_wrong 0.084 / 0.108
// against 0.037 / 0.043): the features do not yet separate a well-seen wrong line
// from a right one, so the calibrated probabilities sit above 0.5 on them. Until
// they do, the safer mapping stays (docs/accuracy.md).
// bias, then one weight per feature in kConfidenceFeatureNames order.
-4.0,
{0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 8.0}
