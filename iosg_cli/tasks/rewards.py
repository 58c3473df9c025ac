"""Rewards of the paper (explorer, coordination push, grasp), from ground-truth features."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from iosg_cli.tasks.features import border_occupancy, objects_on_top, path_crosses
from iosg_cli.types import GroundTruth


@dataclass
class SceneFeatures:
    """What the rewards compare before and after a motion."""

    visible_px: int
    on_top: int
    r_b: float
    n_b: float
    target_center: tuple[float, float] | None   # (row, col) of the visible target, if any


def scene_features(truth: GroundTruth, depth_hm: np.ndarray, ring_px: int = 10) -> SceneFeatures:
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
    """0.5 if border occupancy drops by 0.1; 0.25 if the push crosses the target and it moves."""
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


def push_path_pixels(i: int, j: int, theta: float, length_m: float, resolution: float):
    """Start and end (row, col) of a push in heightmap pixels."""
    n = length_m / resolution
    return (i, j), (i + n * np.sin(theta), j + n * np.cos(theta))


__all__ = ["SceneFeatures", "scene_features", "explorer_reward", "coordination_push_reward", "grasp_reward",
           "push_path_pixels", "path_crosses"]
