geometry:
  focal_px: "1700"
