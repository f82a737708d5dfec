{simulation: {groove: bevel, heading_deg: -3.5e0, flame: 0.8, seed: 42, serial: "SIM \u00e9\x01"}, geometry: {focal_px: 1700, pitch_deg: 12, width: 640, height: 480, cx: 319.5, cy: 239.5}}
