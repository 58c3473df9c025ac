"""From Q-maps to motions: a Q peak at (r, i, j) becomes the world pose and yaw the simulator executes."""

import math
from dataclasses import dataclass

import numpy as np
import pytest

from iosg_cli.geometry import action_pose, pixel_to_world, world_to_pixel
from iosg_cli.policy.coordinator import best_index, decide
from iosg_cli.scene.schema import ObjectSpec, Scene
from iosg_cli.sim.env import TabletopEnv
from iosg_cli.types import Action, Primitive

K = 16


@dataclass
class _Config:
    num_rotations: int = K


class PeakQ:
    """Fixed Q-maps with one peak per head: stands in for a trained network to test the action mapping."""

    config = _Config()

    def __init__(self, shape, push=None, grasp=None):
        self.q_push = np.zeros((K, *shape), np.float32)
        self.q_grasp = np.zeros((K, *shape), np.float32)
        if push:
            self.q_push[push] = 1.0
        if grasp:
            self.q_grasp[grasp] = 1.0

    def q_maps(self, state, device=None):
        assert tuple(state.shape) == (5, *self.q_push.shape[1:])
        return self.q_push, self.q_grasp


def cube_scene(x=0.5, y=0.0, yaw=0.0):
    return Scene(name="cube", task="coordination", objects=[
        ObjectSpec(name="cube", shape="cuboid", color=(1, 0, 0), position=(x, y, 0.017), orientation=(0, 0, yaw),
                   target=True)])


@pytest.mark.parametrize("r,i,j", [(0, 10, 20), (5, 111, 3), (15, 223, 223), (8, 0, 0)])
def test_peak_index_becomes_that_action_and_pose(r, i, j):
    from iosg_cli.types import Workspace

    ws = Workspace()
    q = np.random.default_rng(0).uniform(0, 0.5, (K, 224, 224))
    q[r, i, j] = 2.0
    assert best_index(q) == (r, i, j)
    action = Action(Primitive.GRASP, r, i, j, K)
    pos, yaw = action_pose(action, np.zeros((224, 224), np.float32), ws)
    assert pos[:2] == pytest.approx(pixel_to_world(i, j, ws)) and yaw == pytest.approx(r * 2 * math.pi / K)
    q[r, i, j] = np.nan                                # a NaN never wins
    assert best_index(q) != (r, i, j)


def test_grasp_peak_on_the_cuboid_across_its_narrow_axis_lifts_it():
    with TabletopEnv() as env:
        obs = env.reset(cube_scene(yaw=0.3), 0)
        x, y, _ = env.pose(env.target.body)[0]
        i, j = world_to_pixel(x, y, obs.workspace)
        r = int(round((0.3 + math.pi / 2) / (2 * math.pi / K))) % K     # jaws close across the 4 cm side
        d = decide(PeakQ(obs.heightmaps.depth.shape, push=(0, 5, 5), grasp=(r, i, j)), obs, c_g=0)
        assert d.grasp == (r, i, j) and d.push == (0, 5, 5)
        result = env.step(Action(Primitive.GRASP, *d.grasp, K))
    assert result.grasped_target


@pytest.mark.parametrize("r", [0, 4, 10])
def test_push_peak_behind_the_block_moves_it_along_the_rotation(r):
    theta = r * 2 * math.pi / K
    with TabletopEnv() as env:
        obs = env.reset(cube_scene(), 0)
        start = np.array(env.pose(env.target.body)[0])
        behind = start[:2] - 0.05 * np.array([math.cos(theta), math.sin(theta)])
        i, j = world_to_pixel(*behind, obs.workspace)
        d = decide(PeakQ(obs.heightmaps.depth.shape, push=(r, i, j)), obs, c_g=0)
        env.step(Action(Primitive.PUSH, *d.push, K))
        moved = np.array(env.pose(env.target.body)[0])[:2] - start[:2]
    assert np.linalg.norm(moved) > 0.02
    direction = moved / np.linalg.norm(moved)
    assert direction @ np.array([math.cos(theta), math.sin(theta)]) > 0.9


def iosg(*args):
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-m", "iosg_cli", *args], capture_output=True, text=True)


def test_eval_runs_the_shipped_coordinators_on_one_scene(tmp_path):
    import json

    for policy in ("iosg-coordinator", "gti-coordinator"):
        out = tmp_path / f"{policy}.json"
        res = iosg("eval", "coordination-01", "--policy", policy, "--trials", "1", "--out", str(out))
        assert res.returncode == 0, res.stderr
        report = json.loads(out.read_text())
        steps = report["trial_results"][0]["steps"]
        assert report["policy"] == policy and 1 <= len(steps) <= 5 and report["trial_results"][0]["valid"]
        assert report["policy_options"]["avoid_failed"] is True and report["similarity"] == "tsn"
        assert all(0.0 <= s["decision"]["p_c"] <= 1.0 for s in steps)
        assert all(s["action"]["num_rotations"] == 16 for s in steps)


def test_learned_policy_options_are_checked(tmp_path):
    res = iosg("eval", "coordination-01", "--policy", "heuristic", "--model", "zoo:coordination-default",
               "--out", str(tmp_path / "r.json"))
    assert res.returncode == 2 and "takes no --model" in res.stderr
    res = iosg("eval", "coordination-01", "--policy", "random", "--tau", "0.5", "--out", str(tmp_path / "r.json"))
    assert res.returncode == 2 and "--tau" in res.stderr
    res = iosg("eval", "coordination-01", "--policy", "heuristic", "--repeat-failed", "--out", str(tmp_path / "r.json"))
    assert res.returncode == 2 and "--repeat-failed" in res.stderr
    res = iosg("eval", "coordination-01", "--policy", "iosg-coordinator", "--model", str(tmp_path),
               "--out", str(tmp_path / "r.json"))
    assert res.returncode == 2 and "no dqn/ checkpoint" in res.stderr and "Traceback" not in res.stderr
    assert not (tmp_path / "r.json").exists()


@pytest.mark.parametrize("avoid", [True, False])
def test_a_push_that_changed_nothing_is_not_repeated_on_the_same_scene(avoid):
    from iosg_cli.env import MotionOutcome, StepResult
    from iosg_cli.policy import TrialContext, make_policy
    from iosg_cli.scene.loader import load_scene
    from iosg_cli.scene.shipped import shipped_root

    policy = make_policy("iosg-coordinator", tau=1.0, avoid_failed=avoid)     # p_c < 1 = tau here: always pushes
    with TabletopEnv() as env:
        obs = env.reset(load_scene(shipped_root() / "coordination" / "coordination-01.yaml"), np.random.default_rng(0))
    policy.reset(TrialContext("coordination-01", "coordination", 5, np.random.default_rng(0)))
    first = policy.act(obs)
    assert first.primitive == Primitive.PUSH
    nothing = MotionOutcome("push", np.zeros(3), np.zeros(3))
    policy.feedback(StepResult(first, nothing))
    second = policy.act(obs)                     # the same heightmaps again: the push moved nothing
    same_place = (second.r, second.i, second.j) == (first.r, first.i, first.j)
    if avoid:
        near = math.hypot(second.i - first.i, second.j - first.j) <= policy.memory.config.radius
        assert not (near and abs(second.r - first.r) % K in (0, 1, K - 1))
        policy.reset(TrialContext("coordination-01", "coordination", 5, np.random.default_rng(0)))
        assert policy.act(obs) == first          # a new trial starts with nothing remembered
    else:
        assert same_place                        # a greedy policy repeats itself on an unchanged scene
