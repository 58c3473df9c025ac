"""Simulated tries: motions executed in the simulator and undone, each labelled with its outcome.

The heuristic oracle plans with them; training turns them into dense labels (every try is a
labelled sample of its head) and ``iosg eval-qmaps`` measures how well a Q-map ranks them.
A try needs the simulator's truth interface (``lookahead``, ``execute``, ``truth``), passed in
explicitly: nothing here imports pybullet.

Labels follow the rewards (DESIGN.md): a grasp earns 1 if it held the target, 0.5 if its pixel
lies in the visible target mask, else 0; a push earns the coordination push reward. A try leaves
the scene as it was, so its learning target is its reward alone (no future value).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from iosg_cli.types import Action, GroundTruth, Primitive

SOURCES = ("best", "target", "object", "oracle", "push", "scan")


@dataclass(frozen=True)
class TryOutcome:
    """One try: the action, what it held and its reward label."""

    action: Action
    held_target: bool
    held: bool            # held any object
    reward: float
    source: str = "best"  # how it was chosen: best (the model's), target, object, oracle, push

    def to_dict(self) -> dict:
        a = self.action
        return {"primitive": a.primitive.value, "r": a.r, "i": a.i, "j": a.j, "held_target": self.held_target,
                "held": self.held, "reward": self.reward, "source": self.source}


def distinct_best(q: np.ndarray, n: int, min_distance_px: int, valid: np.ndarray | None = None
                  ) -> list[tuple[int, int, int]]:
    """Up to ``n`` (r, i, j) of a (K, H, W) map, best first, each at least ``min_distance_px`` from the others.

    Each pixel counts with its best rotation; ``valid`` ((H, W) bool) restricts the pixels when it
    leaves any. Non-finite values never count.
    """
    q = np.asarray(q)
    if q.ndim != 3:
        raise ValueError(f"a Q-map must be (K, H, W), got shape {q.shape}")
    values = np.where(np.isfinite(q), q, -np.inf)
    best_r = values.argmax(0)
    best = values.max(0)
    if valid is not None and valid.any():
        best = np.where(valid, best, -np.inf)
    order = np.argsort(-best, axis=None, kind="stable")
    h, w = best.shape
    chosen: list[tuple[int, int, int]] = []
    radius2 = float(min_distance_px) ** 2
    for flat in order:
        if len(chosen) >= n:
            break
        i, j = divmod(int(flat), w)
        if not np.isfinite(best[i, j]):
            break
        if any((i - ci) ** 2 + (j - cj) ** 2 < radius2 for _, ci, cj in chosen):
            continue
        chosen.append((int(best_r[i, j]), i, j))
    return chosen


def scan_grasps(target_mask: np.ndarray, num_rotations: int, rng: np.random.Generator, stride_px: int = 4,
                margin_px: int = 3, rotations: int = 0) -> list[Action]:
    """Grasps on a lattice over a target mask (H, W) grown by ``margin_px``: every ``stride_px``-th pixel
    (the lattice offset drawn from ``rng``), at ``rotations`` jaw angles each (0: all K/2 distinct ones,
    r in [0, K/2); parallel jaws make r and r + K/2 the same grasp), drawn from ``rng`` when fewer."""
    mask = np.asarray(target_mask, bool)
    if mask.ndim != 2:
        raise ValueError(f"a target mask must be (H, W), got shape {mask.shape}")
    if stride_px < 1 or margin_px < 0 or rotations < 0:
        raise ValueError("stride_px must be at least 1, margin_px and rotations not negative")
    if not mask.any():
        return []
    grown = mask
    if margin_px:
        import cv2

        kernel = np.ones((2 * margin_px + 1, 2 * margin_px + 1), np.uint8)
        grown = cv2.dilate(mask.astype(np.uint8), kernel) > 0
    oi, oj = (int(v) for v in rng.integers(stride_px, size=2))
    rows, cols = np.nonzero(grown)
    keep = ((rows - oi) % stride_px == 0) & ((cols - oj) % stride_px == 0)
    half = max(1, num_rotations // 2)
    actions = []
    for i, j in zip(rows[keep], cols[keep]):
        angles = range(half) if not rotations or rotations >= half else rng.choice(half, rotations, replace=False)
        actions.extend(Action(Primitive.GRASP, int(r), int(i), int(j), num_rotations) for r in sorted(angles))
    return actions


def try_grasp(sim, action: Action, depth: np.ndarray, truth: GroundTruth, source: str = "best") -> TryOutcome:
    """Execute a grasp in the simulator, undo it, and label it."""
    from iosg_cli.tasks.rewards import grasp_label

    target = sim.target
    pos, theta, surface = sim.action_geometry(action, depth)
    with sim.lookahead():
        out = sim.execute(Primitive.GRASP, pos, theta, surface)
    held_target = target is not None and out.held_body == target.body
    return TryOutcome(action, bool(held_target), out.held_body is not None, grasp_label(held_target, truth, action),
                      source)


def try_push(sim, action: Action, depth: np.ndarray, truth: GroundTruth, source: str = "push") -> TryOutcome:
    """Execute a push in the simulator, let the scene come to rest, observe, undo it, and label it."""
    from iosg_cli.env import MotionOutcome, StepResult
    from iosg_cli.tasks.rewards import label_reward

    pos, theta, surface = sim.action_geometry(action, depth)
    push_length = sim.config.primitives.push_length
    with sim.lookahead():
        out = sim.execute(Primitive.PUSH, pos, theta, surface)
        sim.settle(1.0)
        after = sim.observe()
        truth_after = sim.truth()
    result = StepResult(action, MotionOutcome("push", np.asarray(out.start, float), np.asarray(out.end, float),
                                              bool(out.blocked), None, int(out.sim_steps), {}))
    reward = label_reward("coordination", action, result, truth, truth_after, depth, after.heightmaps.depth,
                          sim.workspace, push_length)
    return TryOutcome(action, False, False, float(reward), source)


def simulated_tries(sim, actions: list[tuple[Action, str]], depth: np.ndarray, truth: GroundTruth | None = None
                    ) -> list[TryOutcome]:
    """Each (action, source) tried and undone in order; the scene is left exactly as it was."""
    truth = sim.truth() if truth is None else truth
    depth = np.nan_to_num(np.asarray(depth, np.float32), nan=0.0)
    outcomes = []
    for action, source in actions:
        if action.primitive == Primitive.GRASP:
            outcomes.append(try_grasp(sim, action, depth, truth, source))
        else:
            outcomes.append(try_push(sim, action, depth, truth, source))
    return outcomes


def scene_changed(depth_before: np.ndarray, depth_after: np.ndarray, min_pixels: int = 300,
                  threshold: float = 0.01) -> bool:
    """VPG's change test: the depth heightmap changed by more than ``threshold`` (m) in at least ``min_pixels``."""
    a = np.nan_to_num(np.asarray(depth_before, np.float32), nan=0.0)
    b = np.nan_to_num(np.asarray(depth_after, np.float32), nan=0.0)
    if a.shape != b.shape:
        raise ValueError(f"depth heightmaps differ in shape: {a.shape} and {b.shape}")
    return int((np.abs(a - b) > threshold).sum()) >= int(min_pixels)
