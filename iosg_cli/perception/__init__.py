"""Perception: segmentation and similarity backends (built in a later release)."""
