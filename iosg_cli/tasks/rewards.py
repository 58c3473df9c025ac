"""Rewards of the paper (explorer, coordination push, grasp), from ground-truth features."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from iosg_cli.env import StepResult
from iosg_cli.tasks.features import BORDER_RING_PX, border_occupancy, objects_on_top, path_crosses
from iosg_cli.types import Action, GroundTruth, Primitive, Workspace


@dataclass
class SceneFeatures:
    """What the rewards compare before and after a motion."""

    visible_px: int
    on_top: int
    r_b: float
    n_b: float
    target_center: tuple[float, float] | None   # (row, col) of the visible target, if any


def scene_features(truth: GroundTruth, depth_hm: np.ndarray, ring_px: int = BORDER_RING_PX) -> SceneFeatures:
    visible = truth.seg_heightmap == truth.target_id if truth.target_id is not None else np.zeros_like(depth_hm, bool)
    r_b, n_b = border_occupancy(visible, depth_hm, ring_px)
    centre = None
    if visible.any():
        rows, cols = np.nonzero(visible)
        centre = (float(rows.mean()), float(cols.mean()))
    return SceneFeatures(int(visible.sum()), objects_on_top(truth.seg_heightmap, truth.target_footprint, truth.target_id),
                         r_b, n_b, centre)


def explorer_reward(before: SceneFeatures, after: SceneFeatures, push_crosses_target: bool,
                    grow_px: int = 50) -> float:
    """0.5 if the visible target grows by ``grow_px`` or the push crosses it; 0.25 if fewer objects on top."""
    if after.visible_px - before.visible_px >= grow_px or push_crosses_target:
        return 0.5
    if after.on_top < before.on_top:
        return 0.25
    return 0.0


def coordination_push_reward(before: SceneFeatures, after: SceneFeatures, push_crosses_target: bool,
                             target_moved: bool, drop: float = 0.1) -> float:
    """0.5 if border occupancy drops by 0.1; 0.25 if the push crosses the target and it moves.

    Only while the target is still seen afterwards: a push that hides the target or throws it out
    empties its mask (and so its border), which must not count as freeing it.
    """
    if after.visible_px == 0:
        return 0.0
    if before.r_b - after.r_b >= drop:
        return 0.5
    if push_crosses_target and target_moved:
        return 0.25
    return 0.0


def grasp_reward(grasped_target: bool, best_pixel_in_target: bool) -> float:
    """1 if the target is grasped; 0.5 if the best grasp pixel lies in the target mask."""
    if grasped_target:
        return 1.0
    return 0.5 if best_pixel_in_target else 0.0


def grasp_label(held_target: bool, truth: GroundTruth, action: Action) -> float:
    """The grasp reward of a grasp at ``action`` on the scene ``truth`` describes: 1 if it held the target,
    0.5 if its pixel lies in the visible target mask, else 0."""
    mask = visible_target(truth)
    inside = 0 <= action.i < mask.shape[0] and 0 <= action.j < mask.shape[1] and bool(mask[action.i, action.j])
    return float(grasp_reward(bool(held_target), inside))


def push_path_pixels(i: int, j: int, theta: float, length_m: float, resolution: float):
    """Start and end (row, col) of a push in heightmap pixels."""
    n = length_m / resolution
    return (i, j), (i + n * np.sin(theta), j + n * np.cos(theta))


MOVED_PX = 2.0           # 'the target moved': its visible centroid moved this far (pixels) ...
MOVED_AREA_PX = 20       # ... or its visible area changed by this many pixels



def target_moved(before: SceneFeatures, after: SceneFeatures, shift_px: float = MOVED_PX,
                 area_px: int = MOVED_AREA_PX) -> bool:
    """The visible target's centroid moved by ``shift_px`` or its visible area changed by ``area_px``."""
    if abs(after.visible_px - before.visible_px) >= area_px:
        return True
    if before.target_center is None or after.target_center is None:
        return False
    return float(np.hypot(after.target_center[0] - before.target_center[0],
                          after.target_center[1] - before.target_center[1])) >= shift_px


def visible_target(truth: GroundTruth) -> np.ndarray:
    """Heightmap cells where the camera sees the target (the target mask g_t)."""
    if truth.target_id is None:
        return np.zeros(truth.seg_heightmap.shape, bool)
    return truth.seg_heightmap == truth.target_id


def label_reward(task_kind: str, action: Action, result: StepResult, truth_before: GroundTruth,
                 truth_after: GroundTruth, depth_before: np.ndarray, depth_after: np.ndarray,
                 workspace: Workspace, push_length: float) -> float:
    """The reward of one motion (DESIGN.md), from simulator truth before and after it.

    Coordination and search-and-grasp: a grasp earns 1 if it held the target, 0.5 if its pixel lies
    in the visible target mask before the motion, else 0; a push earns 0.5 if the border occupancy
    r_b drops by 0.1, 0.25 if its path crosses the target mask and the target moved, else 0.
    Exploration: ``explorer_reward`` for either primitive (a grasp's path crosses nothing).
    ``push_length`` is the push's travel in metres (the simulator's ``PrimitiveConfig.push_length``).
    """
    from iosg_cli.tasks.task import TASK_TYPES

    if task_kind not in TASK_TYPES:
        raise ValueError(f"unknown task kind {task_kind!r}; expected one of {', '.join(TASK_TYPES)}")
    mask = visible_target(truth_before)
    before = scene_features(truth_before, np.nan_to_num(np.asarray(depth_before, np.float32), nan=0.0))
    after = scene_features(truth_after, np.nan_to_num(np.asarray(depth_after, np.float32), nan=0.0))
    crosses = False
    if action.primitive == Primitive.PUSH:
        start, end = push_path_pixels(action.i, action.j, action.theta, push_length, workspace.resolution)
        crosses = path_crosses(mask, start, end)
    if task_kind == "exploration":
        return float(explorer_reward(before, after, crosses))
    if action.primitive == Primitive.PUSH:
        return float(coordination_push_reward(before, after, crosses, target_moved(before, after)))
    return grasp_label(result.grasped_target, truth_before, action)


__all__ = ["label_reward", "grasp_label", "target_moved", "visible_target", "SceneFeatures", "scene_features", "explorer_reward",
           "coordination_push_reward", "grasp_reward",
           "push_path_pixels", "path_crosses"]
