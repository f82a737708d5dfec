// Placeholder until the first fit (roughly the hand-set gate); written by
// `seamtrack sweep --fit-confidence`. bias, then one weight per feature in
// kConfidenceFeatureNames order.
-4.0,
{0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 8.0}
