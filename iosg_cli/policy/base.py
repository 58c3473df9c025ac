"""The Policy protocol and the policy registry."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from iosg_cli.registry import Registry
from iosg_cli.types import DEFAULT_NUM_ROTATIONS, Action, Observation


@dataclass
class TrialContext:
    """What a policy is told when a trial starts.

    ``simulator`` is the live simulated environment (with its truth interface
    ``truth()`` and physics look-ahead), handed only to privileged (oracle)
    policies; learned policies never get it.
    """

    scene_name: str
    task: str
    max_motions: int
    rng: np.random.Generator
    num_rotations: int = DEFAULT_NUM_ROTATIONS
    simulator: Any = None


@runtime_checkable
class Policy(Protocol):
    """Observation in, action out. A policy may also define ``decision_info() -> dict`` about its
    last decision (a privileged one reports ``lookahead_tries``; the rollout records it per step)
    and ``feedback(result: StepResult)``, called after each motion with its plain outcome."""

    name: str
    privileged: bool

    def reset(self, context: TrialContext) -> None: ...

    def act(self, obs: Observation) -> Action: ...


POLICIES: Registry[Policy] = Registry("policy")


def make_policy(name: str, **kwargs) -> Policy:
    return POLICIES.create(name, **kwargs)
