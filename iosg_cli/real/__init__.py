"""Camera and robot drivers for run-real, and calibration."""
