camera:
  source: [sim
  gain: -1
