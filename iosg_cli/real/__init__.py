"""Running on a real arm and RGB-D camera: calibration, driver plugins, the run loop and its record.

``iosg run-real`` and ``iosg calibrate`` are thin commands over this package; see README, "Running on a real arm".
"""
