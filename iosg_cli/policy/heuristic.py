"""The heuristic oracle: plans with simulator ground truth and physics lookahead.

It grasps the target when a grasp is feasible, and otherwise pushes the
objects that cover or crowd the target away from it (or the target out of the
clutter). Candidates come from the target's true pose; each is tried in the
simulator and undone (``TabletopEnv.lookahead``), and the best is executed.
It is privileged: a yardstick that shows the harness and the physics of PUSH
and GRASP are sound, not a method for real robots. Its simulated tries are part
of its cost: ``decision_info()`` counts them for the last decision.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from iosg_cli import geometry
from iosg_cli.policy.base import POLICIES, TrialContext
from iosg_cli.tasks.features import visibility_threshold
from iosg_cli.types import DEFAULT_NUM_ROTATIONS, Action, Observation, Primitive


@dataclass(frozen=True)
class HeuristicConfig:
    max_grasp_tries: int = 4        # grasp candidates simulated per decision
    max_push_tries: int = 16        # push candidates simulated per decision
    grasps_after_push: int = 2      # grasp candidates tried after each simulated push
    neighbour_distance: float = 0.03
    finger_margin: float = 0.012    # the jaw must open this much wider than the object


@dataclass
class _Candidate:
    action: Action
    prior: float


class HeuristicPolicy:
    name = "heuristic"
    privileged = True

    def __init__(self, config: HeuristicConfig | None = None, **overrides):
        base = config or HeuristicConfig()
        self.config = HeuristicConfig(**{**base.__dict__, **overrides})
        self.env = None
        self.task = "coordination"
        self.motions_left = 5
        self.K = DEFAULT_NUM_ROTATIONS
        self.tries = {"grasp": 0, "push": 0, "grasp_after_push": 0}
        self.grasp_tries: list[tuple[Action, bool]] = []    # grasps simulated on this decision's state

    def decision_info(self) -> dict:
        """Simulated look-ahead tries of the last decision, by kind and in total."""
        return {"lookahead_tries": sum(self.tries.values()), **{f"{k}_tries": v for k, v in self.tries.items()}}

    def reset(self, context: TrialContext) -> None:
        if context.simulator is None:
            raise RuntimeError("the heuristic oracle needs the simulator (it is a privileged baseline)")
        self.env = context.simulator
        self.task = context.task
        self.motions_left = context.max_motions
        self.K = context.num_rotations

    # ------------------------------------------------------------ main loop
    def act(self, obs: Observation) -> Action:
        env = self.env
        depth = obs.heightmaps.depth
        self.motions_left -= 1
        self.tries = dict.fromkeys(self.tries, 0)
        self.grasp_tries = []
        target = env.target
        if target is None:
            return self._fallback(obs)
        threshold = visibility_threshold(obs.workspace)
        visible = int((env.truth().seg_heightmap == target.body).sum())
        exploring = self.task == "exploration" or (self.task == "search-and-grasp" and visible <= threshold // 2)
        grasps = self.grasp_candidates(depth)
        if not exploring:
            for cand in grasps[: self.config.max_grasp_tries]:
                if self._grasp_works(cand.action, depth):
                    return cand.action
            if self.motions_left <= 0 and grasps:
                return grasps[0].action
        best, best_score = None, -math.inf
        for cand in self.push_candidates(obs)[: self.config.max_push_tries]:
            score = self._score_push(cand.action, depth, exploring, threshold) + 0.01 * cand.prior
            if score > best_score:
                best, best_score = cand.action, score
            if score >= 1.0:
                break
        if best is None:
            return grasps[0].action if grasps else self._fallback(obs)
        return best

    def _fallback(self, obs: Observation) -> Action:
        rows, cols = np.nonzero(obs.heightmaps.depth > 0.01)
        if len(rows) == 0:
            h, w = obs.heightmaps.depth.shape
            return Action(Primitive.GRASP, 0, h // 2, w // 2, self.K)
        k = len(rows) // 2
        return Action(Primitive.PUSH, 0, int(rows[k]), int(cols[k]), self.K)

    # ------------------------------------------------------------ geometry of candidates
    def _pixel(self, x: float, y: float):
        ws = self.env.workspace
        i, j = geometry.world_to_pixel(x, y, ws)
        rows, cols = ws.shape
        if 0 <= i < rows and 0 <= j < cols:
            return i, j
        return None

    def _grasp_axes(self):
        """(r, theta, jaw width, centre xy) for each jaw direction the target fits between the fingers."""
        env = self.env
        pts = env.world_points(env.target.body)[:, :2]
        max_width = env.config.hand.max_opening - self.config.finger_margin
        for r in range(self.K // 2):
            theta = geometry.rotation_angle(r, self.K)
            a = np.array([math.cos(theta), math.sin(theta)])
            b = np.array([-a[1], a[0]])
            pa, pb = pts @ a, pts @ b
            width = float(pa.max() - pa.min())
            if width <= max_width:
                yield r, theta, width, a * (pa.max() + pa.min()) / 2 + b * (pb.max() + pb.min()) / 2

    def grasp_candidates(self, depth: np.ndarray) -> list[_Candidate]:
        """Grasps across the target's narrow directions, at its centre, narrowest and freest first."""
        prim = self.env.config.primitives
        tip = max(self._target_top() - prim.grasp_depth, prim.min_grasp_height)
        cands = []
        for r, theta, width, centre in self._grasp_axes():
            pix = self._pixel(*centre)
            if pix is None:
                continue
            a = np.array([math.cos(theta), math.sin(theta)])
            blocked = self._finger_blockage(depth, centre, a, tip)
            cands.append(_Candidate(Action(Primitive.GRASP, r, pix[0], pix[1], self.K), -blocked - width))
        cands.sort(key=lambda c: -c.prior)
        return cands

    def _finger_blockage(self, depth, centre, a, tip: float) -> float:
        """How high the heightmap stands where the open fingers land, above the fingertips' depth ``tip``."""
        hand = self.env.config.hand
        worst = 0.0
        for side in (-1.0, 1.0):
            for off in np.linspace(hand.max_opening / 2, hand.max_opening / 2 + hand.finger_thickness, 3):
                for t in np.linspace(-hand.finger_width / 2, hand.finger_width / 2, 3):
                    p = centre + side * off * a + t * np.array([-a[1], a[0]])
                    pix = self._pixel(*p)
                    if pix is not None:
                        worst = max(worst, float(depth[pix]) - tip)
        return max(worst, 0.0)

    def _target_top(self) -> float:
        return float(self.env.world_points(self.env.target.body)[:, 2].max())

    def push_candidates(self, obs: Observation) -> list[_Candidate]:
        """Pushes of the target and of the objects covering or crowding it, in the K action directions."""
        env = self.env
        target = env.target
        depth = obs.heightmaps.depth
        t_pts = env.world_points(target.body)
        t_centre = (t_pts[:, :2].max(axis=0) + t_pts[:, :2].min(axis=0)) / 2
        subjects = [(target.body, 1.0)]
        for body in env.objects:
            if body == target.body:
                continue
            close = env.p.getClosestPoints(target.body, body, self.config.neighbour_distance)
            if close:
                subjects.append((body, 1.5 if self._covers(body, obs) else 1.0))
        per_subject: dict[int, list[_Candidate]] = {}
        for body, weight in subjects:
            pts = env.world_points(body)[:, :2]
            centre = (pts.max(axis=0) + pts.min(axis=0)) / 2
            for r in range(self.K):
                theta = geometry.rotation_angle(r, self.K)
                d = np.array([math.cos(theta), math.sin(theta)])
                reach = float(((pts - centre) @ -d).max())
                starts = [centre - d * (reach + 0.012)]
                if body == target.body:
                    n = np.array([-d[1], d[0]])
                    half = float(np.abs((pts - centre) @ n).max())
                    starts += [centre - d * (reach + 0.02) + s * n * (half + 0.02) for s in (-1, 1)]
                for start in starts:
                    pix = self._pixel(*start)
                    if pix is None:
                        continue
                    landing = float(depth[pix])
                    away = 1.0 if body == target.body else float(np.dot(d, centre - t_centre) /
                                                               (np.linalg.norm(centre - t_centre) + 1e-9))
                    prior = weight * (1.0 + away) - 20.0 * max(landing - 0.01, 0.0)
                    per_subject.setdefault(body, []).append(
                        _Candidate(Action(Primitive.PUSH, r, pix[0], pix[1], self.K), prior))
        # best few of every subject first, so the target and each neighbour get tried
        for group in per_subject.values():
            group.sort(key=lambda c: -c.prior)
        cands = []
        depth_rank = 0
        while any(depth_rank < len(g) for g in per_subject.values()):
            layer = [g[depth_rank] for g in per_subject.values() if depth_rank < len(g)]
            cands.extend(sorted(layer, key=lambda c: -c.prior))
            depth_rank += 1
        return cands

    def _covers(self, body: int, obs: Observation) -> bool:
        truth = self.env.truth()
        return bool(((truth.seg_heightmap == body) & truth.target_footprint).sum() > 15)

    # ------------------------------------------------------------ lookahead
    def _grasp_works(self, action: Action, depth: np.ndarray) -> bool:
        from iosg_cli.tasks.tries import try_grasp

        self.tries["grasp"] += 1
        held = try_grasp(self.env, action, depth, self.env.truth()).held_target
        self.grasp_tries.append((action, held))
        return held

    def _score_push(self, action: Action, depth: np.ndarray, exploring: bool, threshold: int) -> float:
        env = self.env
        target = env.target.body
        pos, theta, surface = env.action_geometry(action, depth)
        self.tries["push"] += 1
        with env.lookahead():
            before = {b: np.array(env.pose(b)[0]) for b in env.objects}
            env.execute(Primitive.PUSH, pos, theta, surface)
            env.settle(1.0)
            moved = max(float(np.linalg.norm(np.array(env.pose(b)[0]) - p)) for b, p in before.items())
            if moved < 0.005:
                return -0.5          # the push touched nothing
            t_pos, _ = env.pose(target)
            if not env.workspace.contains_xy(t_pos[0], t_pos[1]) or t_pos[2] < -0.02:
                return -1.0
            if exploring:
                visible = env.visible_target_pixels()
                return min(visible / max(threshold, 1), 1.0) + (0.5 if visible > threshold else 0.0)
            return self._score_after_push()

    def _score_after_push(self) -> float:
        env = self.env
        target = env.target.body
        for cand in self.grasp_candidates_simple()[: self.config.grasps_after_push]:
            pos, theta, surface = cand
            self.tries["grasp_after_push"] += 1
            with env.lookahead():
                out = env.execute(Primitive.GRASP, pos, theta, surface)
                if out.held_body == target:
                    return 1.0
        return 0.8 * self._clearance()

    def grasp_candidates_simple(self):
        """Grasp poses straight from the target's pose (no heightmap), narrowest first."""
        top = self._target_top()
        axes = sorted(self._grasp_axes(), key=lambda axis: axis[2])
        return [(np.array([centre[0], centre[1], top]), theta, top) for _, theta, _, centre in axes]

    def _clearance(self) -> float:
        """0..1: free space on both jaw sides of the target's best grasp axis."""
        env = self.env
        target = env.target.body
        gaps = []
        for body in env.objects:
            if body == target:
                continue
            for c in env.p.getClosestPoints(target, body, 0.04):
                d = np.array(c[6][:2]) - np.array(c[5][:2])
                norm = np.linalg.norm(d)
                gaps.append((max(c[8], 0.0), d / norm if norm > 1e-6 else np.zeros(2)))
        if not gaps:
            return 1.0
        scores = []
        for r in range(self.K // 2):
            theta = geometry.rotation_angle(r, self.K)
            a = np.array([math.cos(theta), math.sin(theta)])
            sides = [min([g for g, n in gaps if float(n @ a) * s > 0.5] or [0.03]) for s in (1.0, -1.0)]
            scores.append(min(min(sides), 0.03) / 0.03)
        return 0.75 * max(scores) + 0.25 * float(np.mean(scores))


@POLICIES.register("heuristic")
def _make_heuristic(**kwargs) -> HeuristicPolicy:
    return HeuristicPolicy(**kwargs)
