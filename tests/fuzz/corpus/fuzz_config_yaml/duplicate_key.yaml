camera:
  gain: 1
  gain: 2
