"""The paper's grasp and push rewards, labelled from simulator truth in constructed situations."""

import numpy as np
import pytest

from iosg_cli.geometry import rotation_index, world_to_pixel
from iosg_cli.scene.schema import ObjectSpec, Scene
from iosg_cli.sim.env import TabletopEnv
from iosg_cli.tasks.rewards import label_reward
from iosg_cli.types import Action, Primitive

K = 16


def scene(*objects):
    return Scene(name="constructed", task="coordination", objects=list(objects))


def block(name, x, y, size=(0.04, 0.04, 0.04), target=False, color=(0.7, 0.7, 0.7)):
    return ObjectSpec(name=name, shape="cuboid", size=size, color=(1, 0, 0) if target else color,
                      position=(x, y, size[2] / 2 + 0.002), target=target)


def reward_of(objects, primitive, x, y, theta):
    """Reset to the objects, act at world (x, y) with yaw theta, return the labelled reward."""
    with TabletopEnv() as env:
        obs = env.reset(scene(*objects), 0)
        before = env.truth()
        i, j = world_to_pixel(x, y, obs.workspace)
        action = Action(primitive, rotation_index(theta, K), i, j, K)
        result = env.step(action)
        nxt = env.observe()
        return label_reward("coordination", action, result, before, env.truth(), obs.heightmaps.depth,
                            nxt.heightmaps.depth, obs.workspace, env.config.primitives.push_length)


def test_grasping_the_target_earns_one():
    assert reward_of([block("t", 0.5, 0.0, target=True)], Primitive.GRASP, 0.5, 0.0, 0.0) == 1.0


def test_a_failed_grasp_on_the_target_earns_half_and_one_beside_it_nothing():
    wide = block("t", 0.5, 0.0, size=(0.12, 0.12, 0.03), target=True)      # wider than the open jaws
    assert reward_of([wide], Primitive.GRASP, 0.5, 0.0, 0.0) == 0.5
    assert reward_of([wide], Primitive.GRASP, 0.65, 0.15, 0.0) == 0.0


def test_pushing_the_target_along_earns_a_quarter():
    # isolated target: the border stays empty (no drop of r_b), the push crosses it and moves it
    assert reward_of([block("t", 0.5, 0.0, target=True)], Primitive.PUSH, 0.45, 0.0, 0.0) == 0.25


def test_pushing_a_neighbour_away_from_the_target_earns_half():
    objects = [block("t", 0.5, 0.0, target=True), block("n", 0.5, 0.045)]
    # start behind the neighbour (-x) and push it along +x, out of the ring around the target
    assert reward_of(objects, Primitive.PUSH, 0.45, 0.052, 0.0) == pytest.approx(0.5)


def test_a_push_in_free_space_earns_nothing():
    assert reward_of([block("t", 0.5, 0.0, target=True)], Primitive.PUSH, 0.62, -0.15, 0.0) == 0.0
