"""Random baseline: a random primitive, rotation and pixel on the objects."""

from __future__ import annotations

import numpy as np

from iosg_cli.policy.base import POLICIES, TrialContext
from iosg_cli.types import DEFAULT_NUM_ROTATIONS, Action, Observation, Primitive


class RandomPolicy:
    """Picks PUSH or GRASP with equal chance, a random rotation and a random occupied pixel."""

    name = "random"
    privileged = False

    def __init__(self, min_height: float = 0.01):
        self.min_height = min_height
        self.rng = np.random.default_rng(0)
        self.num_rotations = DEFAULT_NUM_ROTATIONS

    def reset(self, context: TrialContext) -> None:
        self.rng = context.rng
        self.num_rotations = context.num_rotations

    def act(self, obs: Observation) -> Action:
        depth = obs.heightmaps.depth
        rows, cols = np.nonzero(depth > self.min_height)
        if len(rows) == 0:
            rows, cols = np.nonzero(np.ones_like(depth, dtype=bool))
        k = int(self.rng.integers(len(rows)))
        primitive = Primitive.GRASP if self.rng.random() < 0.5 else Primitive.PUSH
        r = int(self.rng.integers(self.num_rotations))
        return Action(primitive, r, int(rows[k]), int(cols[k]), self.num_rotations)


@POLICIES.register("random")
def _make_random(**kwargs) -> RandomPolicy:
    return RandomPolicy(**kwargs)
