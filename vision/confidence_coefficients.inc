// Placeholder until the first fit; written by `seamtrack sweep --fit-confidence`.
// bias, then one weight per feature in kConfidenceFeatureNames order.
-3.0,
{6.0, 1.0, -1.0, -4.0, -6.0, -1.0, 0.0, 0.0}
