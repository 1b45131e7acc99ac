"""inkface sender: video capture, the colour-based face tracker, calibration, daemon."""
