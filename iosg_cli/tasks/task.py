"""The three task types and their success rules (the evaluation protocol of IOSG and GTI; see README).

Tasks judge with simulator ground truth when it is given (``truth``, a GroundTruth of the
observation); without it (a real robot) only the step results (what the hand holds) count.
"""

from __future__ import annotations

from dataclasses import dataclass

from iosg_cli.scene.schema import Scene
from iosg_cli.env import StepResult
from iosg_cli.tasks.features import count_clusters, visibility_threshold
from iosg_cli.types import GroundTruth, Observation


@dataclass
class TaskState:
    motions: int = 0
    limit: int = 5
    n_cluster: int = 1
    success: bool = False
    done: bool = False
    reason: str = ""


class Task:
    """A task decides when a trial ends and whether it succeeded."""

    kind = "task"

    def __init__(self, scene: Scene):
        self.scene = scene

    def start(self, obs: Observation, truth: GroundTruth | None = None) -> TaskState:
        n_cluster = count_clusters(obs.heightmaps.depth)
        state = TaskState(limit=self.scene.motion_limit(n_cluster), n_cluster=n_cluster)
        self.check(state, obs, None, truth)
        return state

    def update(self, state: TaskState, obs: Observation, result: StepResult,
               truth: GroundTruth | None = None) -> TaskState:
        state.motions += 1
        if not result.valid:
            state.done, state.reason = True, "invalid: " + ", ".join(a.kind for a in result.anomalies if a.invalidates)
            return state
        if truth is not None and truth.target_id is None and not result.grasped_target:
            state.done, state.reason = True, "target lost"
            return state
        self.check(state, obs, result, truth)
        if not state.done and state.motions >= state.limit:
            state.done, state.reason = True, "motion limit"
        return state

    def check(self, state: TaskState, obs: Observation, result: StepResult | None,
              truth: GroundTruth | None) -> None:
        raise NotImplementedError


class GraspTargetTask(Task):
    """Coordination and search-and-grasp: success when the target is grasped."""

    def check(self, state, obs, result, truth):
        if result is not None and result.grasped_target:
            state.success, state.done, state.reason = True, True, "target grasped"


class CoordinationTask(GraspTargetTask):
    kind = "coordination"


class SearchAndGraspTask(GraspTargetTask):
    kind = "search-and-grasp"


class ExplorationTask(Task):
    """Success when the target is visible over 8 cm^2 (200 px at 2 mm) of the heightmap."""

    kind = "exploration"

    def check(self, state, obs, result, truth):
        if truth is None or truth.target_id is None:
            return
        visible = int((truth.seg_heightmap == truth.target_id).sum())
        if visible > visibility_threshold(obs.workspace):
            state.success, state.done = True, True
            state.reason = "target visible" if result is not None else "target visible at start"


TASK_TYPES = {"coordination": CoordinationTask, "exploration": ExplorationTask,
              "search-and-grasp": SearchAndGraspTask}


def make_task(scene: Scene) -> Task:
    return TASK_TYPES[scene.task](scene)
