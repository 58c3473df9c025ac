"""How sharp grasp outcomes are: the best top-1 a Q-map of limited resolution could reach on scanned states.

A scan (``tasks.tries.scan_grasps``) tries every grasp on a lattice over a target, at every distinct jaw
angle, and records which held it. A Q-map that knew, for every grasp, the exact share of grasps that
hold within ``radius_px`` pixels and ``rotation_steps`` jaw angles of it (the best a map that cannot
resolve finer detail can know) would execute a grasp of highest share; ``local_rate_ceiling`` gives how
often that grasp holds. With radius 0 and no rotation tolerance it is 1 wherever something holds; as
the neighbourhood grows to the size of what a Q-map resolves, it says how much top-1 success its
resolution allows. Pure numpy.
"""

from __future__ import annotations

import numpy as np


def neighbourhood_rates(actions: np.ndarray, held: np.ndarray, radius_px: float, rotation_steps: int,
                        num_angles: int) -> np.ndarray:
    """For each try (r, i, j) of one state, the share of tries that held within ``radius_px`` pixels and
    ``rotation_steps`` jaw angles (cyclic over ``num_angles``, e.g. K/2 for parallel jaws) of it."""
    a = np.asarray(actions, np.int64).reshape(-1, 3)
    h = np.asarray(held, bool).reshape(-1)
    if len(a) != len(h):
        raise ValueError(f"{len(a)} tries but {len(h)} outcomes")
    if len(a) == 0:
        return np.zeros(0)
    dr = np.abs(a[:, None, 0] - a[None, :, 0]) % num_angles
    dr = np.minimum(dr, num_angles - dr)
    d2 = (a[:, None, 1] - a[None, :, 1]) ** 2 + (a[:, None, 2] - a[None, :, 2]) ** 2
    near = (d2 <= radius_px ** 2) & (dr <= rotation_steps)
    return (near * h[None]).sum(1) / near.sum(1)


def expected_top1(scores: np.ndarray, held: np.ndarray) -> float:
    """How often the highest-scoring try holds, ties taken uniformly at random (their mean outcome)."""
    scores, held = np.asarray(scores, float), np.asarray(held, bool)
    best = scores == scores.max()
    return float(held[best].mean())


def local_rate_ceiling(states: list[tuple[np.ndarray, np.ndarray]], radius_px: float, rotation_steps: int,
                       num_angles: int) -> dict:
    """Mean top-1 success over the states where some scanned try held, for the grasp of highest
    neighbourhood rate; ``states`` are (actions (n, 3) as r, i, j; held (n,)) per state."""
    tops = [expected_top1(neighbourhood_rates(a, h, radius_px, rotation_steps, num_angles), h)
            for a, h in states if np.asarray(h, bool).any()]
    return {"radius_px": float(radius_px), "rotation_steps": int(rotation_steps), "graspable_states": len(tops),
            "top1_success": float(np.mean(tops)) if tops else None}
