// Fitted by `seamtrack sweep --fit-confidence /tmp/fit2.inc --seed 1 --fit-sequences 400 --fit-frames 20 --test-sequences 100 --test-frames 20` (seamtrack sweep --fit-confidence).
// Training set: 400 sequences x 20 frames, both modes.
// Test set (100 sequences x 20 frames): ECE detect 0.0407, track 0.0363 (compiled model: 0.0398, 0.0365).
// Test set confident_wrong: detect 0.0005, track 0.0005 (compiled model: 0.0005, 0.0005).
// Two models {bias, {one weight per feature}}: the lines the gate asserts, then those it
// withholds (capped below 0.5, vision/confidence_model.hpp). Features in order:
// coverage log_snr residual_px ambiguity close_rival spacing_z tracked moved_px partner_coverage gate
// asserted: 27500 samples (line placed), 27218 correct, 0 skipped (non-finite); train log-loss 0.03010.
{-4.865126003,
 {-0.340809064, 0.1208587376, 9.981196352, -3.41331524, 26.79328465, -1.404986127, -0.4074245573, -0.2652116362, 5.737574782, 4.780297021}},
// withheld: 3734 samples (line placed), 1724 correct, 0 skipped (non-finite); train log-loss 0.34095.
{-7.759235397,
 {7.509265421, -0.2542884918, -0.06386176394, -0.06829951516, 0.2395152433, -0.234347609, 4.700937411, -1.356615097, 5.828772929, 4.198164571}}
