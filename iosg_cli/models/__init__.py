"""Learned models (TSN, DQN, classifiers): configuration_*.py + modeling_*.py each."""
