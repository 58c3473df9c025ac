"""The Environment protocol, the truth interface and the one episode loop."""

import subprocess
import sys
from dataclasses import fields

import numpy as np
import pytest

from iosg_cli.env import Environment, MotionOutcome, StepResult, TruthSource
from iosg_cli.geometry import make_action, world_to_pixel
from iosg_cli.policy import make_policy
from iosg_cli.rollout import rollout
from iosg_cli.scene.schema import ObjectSpec, Scene
from iosg_cli.sim.env import TabletopEnv
from iosg_cli.tasks import make_task
from iosg_cli.types import Observation


def one_cube(x=0.5, y=0.0):
    return Scene(name="one", task="coordination", objects=[
        ObjectSpec(name="cube", shape="cube", color=(1, 0, 0), position=(x, y, 0.022), target=True)])


def test_tabletop_env_implements_the_protocols_and_observations_carry_no_truth():
    with TabletopEnv() as env:
        assert isinstance(env, Environment) and isinstance(env, TruthSource)
        obs = env.reset(one_cube(), 0)
        assert env.load_report is not None and env.load_report.valid
        assert "truth" not in {f.name for f in fields(Observation)}
        truth = env.truth()
        visible = truth.seg_heightmap == truth.target_id
        assert visible.sum() > 200 and truth.target_footprint[visible].mean() > 0.95
        body = env.target.body
        pos = env.pose(body)[0]
        i, j = world_to_pixel(pos[0], pos[1], obs.workspace)
        result = env.step(make_action("grasp", 0, i, j))
    assert isinstance(result, StepResult) and isinstance(result.outcome, MotionOutcome)
    assert result.grasped_target and result.outcome.held == "cube"
    for value in vars(result.outcome).values():       # plain data: no pybullet body ids anywhere
        assert not isinstance(value, int) or isinstance(value, bool) or value == result.outcome.sim_steps


def test_rollout_runs_the_oracle_and_refuses_a_privileged_policy_without_truth():
    scene = one_cube()
    with TabletopEnv() as env:
        episode = rollout(env, scene, make_policy("heuristic"), make_task(scene), seed=3, truth=env)
        assert episode.success and episode.motions == 1 and episode.steps[0]["grasped_target"]
        assert episode.steps[0]["visible_before"] > 200
        with pytest.raises(ValueError, match="privileged"):
            rollout(env, scene, make_policy("heuristic"), make_task(scene), seed=3, truth=None)


def test_rollout_without_truth_still_ends_on_the_motion_limit():
    scene = Scene(name="one", task="coordination", max_motions=2, objects=one_cube().objects)
    seen = []
    with TabletopEnv() as env:
        episode = rollout(env, scene, make_policy("random"), make_task(scene), seed=0,
                          on_step=lambda tr: seen.append((tr.index, tr.truth_before, tr.action.primitive.value)))
    assert episode.motions == len(seen) <= 2
    assert [s[0] for s in seen] == list(range(len(seen))) and all(s[1] is None for s in seen)
    assert "visible_target_px" not in episode.steps[0]          # no truth: nothing simulator-only recorded


def test_same_seed_same_episode():
    scene = Scene(name="one", task="coordination", max_motions=3, objects=one_cube().objects)
    runs = []
    for _ in range(2):
        with TabletopEnv() as env:
            runs.append(rollout(env, scene, make_policy("random"), make_task(scene), seed=11, truth=env).steps)
    assert runs[0] == runs[1]


@pytest.mark.parametrize("module", ["iosg_cli.policy", "iosg_cli.scene.schema", "iosg_cli.env", "iosg_cli.rollout",
                                    "iosg_cli.tasks", "iosg_cli.models.dqn", "iosg_cli.models.coordinator",
                                    "iosg_cli.policy.coordinator"])
def test_importing_policies_models_and_the_schema_leaves_pybullet_out(module):
    code = f"import sys, {module}; print('pybullet' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_number_of_rotations_has_one_default():
    import iosg_cli
    from pathlib import Path

    root = Path(iosg_cli.__file__).parent
    literal = [p.relative_to(root).as_posix() for p in root.rglob("*.py")
               if "num_rotations: int = 16" in p.read_text() or "num_rotations=16" in p.read_text()]
    assert literal == [], f"K written as a literal in {literal}; use types.DEFAULT_NUM_ROTATIONS"
    assert np.isclose(make_action("push", 4, 0, 0).theta, np.pi / 2)
