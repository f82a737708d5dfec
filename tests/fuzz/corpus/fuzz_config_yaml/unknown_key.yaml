engine:
  expected_spacing: 35
