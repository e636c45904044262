"""Computer vision on the time-lapse frames: frame QC, calibration, ripple features."""
