"""Simulated tries: executed in the real simulator and undone, labelled by what happened."""

import numpy as np

from iosg_cli.policy.heuristic import HeuristicPolicy
from iosg_cli.policy.base import TrialContext
from iosg_cli.scene.schema import ObjectSpec, Scene, JitterSpec
from iosg_cli.sim.env import TabletopEnv
from iosg_cli.tasks.tries import simulated_tries
from iosg_cli.types import Action, Primitive


def _scene():
    block = ObjectSpec(name="target", shape="cube", size=(0.04, 0.04, 0.04), color=(1.0, 0.0, 0.0),
                       position=(0.5, 0.0, 0.021), orientation=(0.0, 0.0, 0.0), target=True)
    other = ObjectSpec(name="other", shape="cuboid", size=(0.08, 0.03, 0.03), color=(0.7, 0.7, 0.7),
                       position=(0.6, 0.1, 0.016), orientation=(0.0, 0.0, 0.3))
    return Scene(name="two", task="coordination", objects=[block, other], jitter=JitterSpec(0.0, 0.0))


def test_a_grasp_on_the_target_holds_it_one_beside_it_does_not_and_the_scene_is_left_as_it_was():
    with TabletopEnv() as env:
        obs = env.reset(_scene(), seed=0)
        depth = obs.heightmaps.depth
        truth = env.truth()
        ws = env.workspace
        i, j = int(round((0.0 - ws.y[0]) / ws.resolution)), int(round((0.5 - ws.x[0]) / ws.resolution))
        table_i, table_j = i + 40, j - 60                  # bare table, 8 cm and 12 cm away
        on, off, push = (Action(Primitive.GRASP, 0, i, j, 16), Action(Primitive.GRASP, 0, table_i, table_j, 16),
                         Action(Primitive.PUSH, 0, i, j - 30, 16))
        before = {b: env.pose(b) for b in env.objects}
        outcomes = simulated_tries(env, [(on, "best"), (off, "object"), (push, "push")], depth, truth)
        assert [o.held_target for o in outcomes] == [True, False, False]
        assert [o.reward for o in outcomes[:2]] == [1.0, 0.0]
        assert outcomes[2].reward > 0                       # the push path crosses the target and moves it
        for body, (pos, quat) in before.items():            # everything is where it was
            assert np.allclose(env.pose(body)[0], pos, atol=1e-6)
        assert np.abs(env.observe().heightmaps.depth - depth).max() < 1e-6


def test_the_oracles_candidates_are_grasps_on_the_target_that_hold():
    with TabletopEnv() as env:
        obs = env.reset(_scene(), seed=0)
        oracle = HeuristicPolicy()
        oracle.reset(TrialContext("two", "coordination", 5, np.random.default_rng(0), 16, simulator=env))
        cands = [(c.action, "oracle") for c in oracle.grasp_candidates(obs.heightmaps.depth)[:2]]
        outcomes = simulated_tries(env, cands, obs.heightmaps.depth)
        assert outcomes and all(o.held_target and o.source == "oracle" for o in outcomes)
