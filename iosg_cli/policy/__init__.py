"""Policies: observation in, action out. Look them up by name in ``POLICIES``."""

from iosg_cli.policy.base import POLICIES, Policy, TrialContext, make_policy  # noqa: F401
from iosg_cli.policy import random_policy, heuristic, coordinator  # noqa: F401  (register built-ins)
