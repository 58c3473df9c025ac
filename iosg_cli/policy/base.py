"""The Policy protocol and the policy registry."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from iosg_cli.registry import Registry
from iosg_cli.types import Action, Observation


@dataclass
class TrialContext:
    """What a policy is told when a trial starts.

    ``simulator`` is the live environment, handed only to privileged (oracle)
    policies that plan with simulator ground truth; learned policies must not
    use it.
    """

    scene_name: str
    task: str
    max_motions: int
    rng: np.random.Generator
    num_rotations: int = 16
    simulator: Any = None


@runtime_checkable
class Policy(Protocol):
    """Observation in, action out. A policy may also define ``decision_info() -> dict`` about its
    last decision (a privileged one reports ``lookahead_tries``); the runner records it per step."""

    name: str
    privileged: bool

    def reset(self, context: TrialContext) -> None: ...

    def act(self, obs: Observation) -> Action: ...


POLICIES: Registry[Policy] = Registry("policy")


def make_policy(name: str, **kwargs) -> Policy:
    return POLICIES.create(name, **kwargs)
