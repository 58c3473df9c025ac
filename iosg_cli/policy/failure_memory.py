"""Do not repeat a motion that just failed on an unchanged scene.

A greedy policy over Q-maps is deterministic: if a push moves nothing, or a grasp
holds nothing and leaves the scene as it was, the next observation is the same
and so is the next decision, until the motion budget runs out. VPG detects
"no change" by comparing depth heightmaps (Zeng et al. 2018); GTI lowers its push
Q-map around the most recent failed push (Yang et al. 2020). This memory does both
for the coordinator: after a motion that left the depth heightmap unchanged, or a
grasp that held nothing, the pixels within ``radius`` of that motion (at its
rotation and the neighbouring ones) are excluded from the next argmax of that
primitive's Q-map. The memory empties as soon as a motion changes the scene.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from iosg_cli.types import Action, Primitive


@dataclass
class FailureMemoryConfig:
    radius: int = 6                  # pixels around a failed motion excluded next time (12 mm at 2 mm/px)
    rotation_spread: int = 1         # neighbouring rotations excluded on each side
    changed_height: float = 0.01     # m: a heightmap pixel changed if it moved by more than this
    changed_pixels: int = 150        # the scene changed if more pixels than this changed


def _nothing_failed() -> dict:
    return {Primitive.PUSH: [], Primitive.GRASP: []}


@dataclass
class FailureMemory:
    """Failed motions since the scene last changed, as exclusion masks over (K, H, W) Q-maps."""

    config: FailureMemoryConfig = field(default_factory=FailureMemoryConfig)
    failed: dict = field(default_factory=lambda: _nothing_failed())
    _depth: np.ndarray | None = None
    _action: Action | None = None
    _held: bool = False

    def reset(self) -> None:
        self.failed = _nothing_failed()
        self._depth, self._action, self._held = None, None, False

    def changed(self, before: np.ndarray, after: np.ndarray) -> bool:
        """True if more than ``changed_pixels`` heightmap pixels moved by more than ``changed_height``."""
        diff = np.abs(np.nan_to_num(after, nan=0.0) - np.nan_to_num(before, nan=0.0))
        return int((diff > self.config.changed_height).sum()) > self.config.changed_pixels

    def acted(self, action: Action, depth: np.ndarray) -> None:
        """The policy chose ``action`` on the depth heightmap ``depth``."""
        self._action, self._depth, self._held = action, np.array(depth, np.float32), False

    def outcome(self, held_something: bool) -> None:
        """What the gripper reported after the motion (a real robot knows whether it holds an object)."""
        self._held = bool(held_something)

    def observe(self, depth: np.ndarray) -> None:
        """The new depth heightmap: remember the last motion as failed, or forget everything if the scene changed."""
        action, before = self._action, self._depth
        self._action = None
        if action is None or before is None:
            return
        if self.changed(before, depth):
            self.failed = _nothing_failed()
            return
        if action.primitive == Primitive.GRASP and self._held:
            return
        self.failed[action.primitive].append((action.r, action.i, action.j))

    def allowed(self, primitive: Primitive, shape: tuple[int, int, int]) -> np.ndarray | None:
        """(K, H, W) bool: False around this primitive's failed motions; None when nothing is excluded."""
        entries = self.failed[primitive]
        if not entries:
            return None
        K, H, W = shape
        cfg = self.config
        ii, jj = np.ogrid[:H, :W]
        ok = np.ones(shape, bool)
        for r, i, j in entries:
            disc = (ii - i) ** 2 + (jj - j) ** 2 <= cfg.radius ** 2
            rots = {(r + dr) % K for dr in range(-cfg.rotation_spread, cfg.rotation_spread + 1)}
            if primitive == Primitive.GRASP:      # parallel jaws: rotation r + K/2 is the same grasp
                rots |= {(x + K // 2) % K for x in rots}
            for x in rots:
                ok[x] &= ~disc
        return ok
