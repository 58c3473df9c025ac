"""Learned models, one folder each with configuration_*.py and modeling_*.py."""
