"""The Environment protocol and the plain result types every environment returns (no pybullet here).

An environment is reset to a scene, observed, and stepped with actions:

    obs = env.reset(scene, seed)        # -> Observation (what a real robot sees)
    result = env.step(action)           # -> StepResult (plain data: what the motion did)
    obs = env.observe()
    env.close()

``iosg_cli.sim.env.TabletopEnv`` implements it on pybullet; a real robot implements it
on its camera and arm drivers. Simulator ground truth never travels on an Observation:
an environment that knows it also implements ``TruthSource`` and is handed explicitly
to tasks, rewards and privileged policies.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from iosg_cli.types import Action, GroundTruth, Observation, Workspace

if TYPE_CHECKING:   # the schema module is pybullet-free too; imported lazily to keep this one light
    from iosg_cli.scene.schema import Scene

LOST = ("left_workspace", "fell_through", "exploded")     # kinds of anomaly that remove the object
INVALIDATING = ("fell_through", "exploded", "unsettled", "scattered", "displaced", "overlapping")


@dataclass
class Anomaly:
    """Something that went wrong in the simulation; ``detail`` says what, in words a user can act on.

    Kinds: left_workspace, fell_through, exploded (an object, removed); unsettled (the scene kept
    moving); scattered (the scene: too many objects left the workspace while settling); displaced
    (an object moved farther sideways than the limit while settling); overlapping (the scene: objects
    start so far into each other that separating them gently would move one beyond that limit).
    """

    kind: str
    object: str
    detail: str = ""

    @property
    def invalidates(self) -> bool:
        return self.kind in INVALIDATING

    @property
    def message(self) -> str:
        """One line for the console: 'displaced (box3): moved 7.2 cm sideways while settling (limit 5.0 cm)'."""
        return f"{self.kind} ({self.object}): {self.detail}" if self.detail else f"{self.kind} ({self.object})"

    def to_dict(self) -> dict:
        return {"kind": self.kind, "object": self.object, "detail": self.detail}


def describe_anomalies(anomalies) -> str:
    """'kind (object): detail; ...' for the anomalies that invalidate a trial."""
    return "; ".join(a.message for a in anomalies if a.invalidates) or "no reason given"


@dataclass
class LoadReport:
    """How loading a scene went: what moved while settling and what went wrong."""

    moved: list[tuple[str, float]] = field(default_factory=list)   # objects that moved > 1 cm while settling
    anomalies: list[Anomaly] = field(default_factory=list)
    resettled: int = 0
    overlap: float = 0.0                     # deepest interpenetration found before dynamics, m (for
                                             # overlaps deeper than about 1 cm Bullet's depth is a lower bound)
    overlap_pair: tuple[str, str] | None = None
    lost: int = 0                            # objects that left the workspace (or fell or flew) while settling
    n_objects: int = 0

    @property
    def valid(self) -> bool:
        return not any(a.invalidates for a in self.anomalies)

    @property
    def reasons(self) -> list[str]:
        """Why the load is invalid, one line per invalidating anomaly (empty when valid)."""
        return [a.message for a in self.anomalies if a.invalidates]


@dataclass
class MotionOutcome:
    """What the hand did during one primitive (world frame, metres)."""

    primitive: str
    start: np.ndarray
    end: np.ndarray
    blocked: bool = False          # the fingers met something before reaching the planned height
    held: str | None = None        # name of the object held after a grasp
    sim_steps: int = 0
    details: dict = field(default_factory=dict)


@dataclass
class StepResult:
    """The result of ``Environment.step``: plain data, no simulator handles."""

    action: Action
    outcome: MotionOutcome
    grasped: str | None = None             # name of the object that was held
    grasped_target: bool = False
    anomalies: list[Anomaly] = field(default_factory=list)

    @property
    def valid(self) -> bool:
        return not any(a.invalidates for a in self.anomalies)


@runtime_checkable
class Environment(Protocol):
    """A tabletop the policy acts on: reset to a scene, observe, step, close."""

    workspace: Workspace
    load_report: LoadReport | None     # how the last reset went (``valid`` False: do not trust the scene)

    def reset(self, scene: "Scene", seed: int | np.random.Generator | None = None) -> Observation: ...

    def observe(self) -> Observation: ...

    def step(self, action: Action) -> StepResult: ...

    def close(self) -> None: ...


@runtime_checkable
class TruthSource(Protocol):
    """Simulator ground truth for the last observation: for tasks, rewards and privileged policies only."""

    def truth(self) -> GroundTruth: ...


__all__ = ["Environment", "TruthSource", "StepResult", "MotionOutcome", "LoadReport", "Anomaly",
           "describe_anomalies", "LOST", "INVALIDATING"]
