"""A policy bundle's layout: dqn/ beside one folder per coordinator (no torch needed to name them)."""

VARIANTS = ("iosg", "gti")                                            # f_a, GTI's five-feature MLP
BUNDLE_FOLDERS = {"iosg": "coordinator", "gti": "gti-coordinator"}   # their folders beside dqn/
