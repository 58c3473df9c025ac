"""PUSH and GRASP in the real simulator."""

import math

import numpy as np
import pytest

from iosg_cli.geometry import make_action, rotation_index, world_to_pixel
from iosg_cli.scene.schema import ObjectSpec, Scene
from iosg_cli.sim.env import TabletopEnv
from iosg_cli.sim.shapes import DEFAULT_SIZES, SHAPES

# shapes whose narrow (graspable) axis is their local y axis
NARROW_Y = {"cuboid", "arch"}


def one_block(shape, yaw=0.0, x=0.5, y=0.0):
    return Scene(name="one", objects=[ObjectSpec(name="block", shape=shape, color=(1, 0, 0),
                                                 position=(x, y, DEFAULT_SIZES[shape][2] / 2 + 0.002),
                                                 orientation=(0, 0, yaw), target=True)])


@pytest.mark.parametrize("shape", SHAPES)
def test_centred_grasp_succeeds_on_every_shape(shape):
    rng = np.random.default_rng(7)
    yaws = rng.uniform(-math.pi, math.pi, 20)
    held = 0
    for yaw in yaws:
        with TabletopEnv() as env:
            env.load(one_block(shape, yaw), np.random.default_rng(0))
            obs = env.observe()
            theta = yaw + (math.pi / 2 if shape in NARROW_Y else 0.0)
            pos = env.pose(env.target.body)[0]
            i, j = world_to_pixel(pos[0], pos[1], env.workspace)
            result = env.step(make_action("grasp", rotation_index(theta, 16), i, j), obs.heightmaps.depth)
            held += result.grasped_target
    assert held / len(yaws) >= 0.95, f"{shape}: {held}/{len(yaws)} grasps held"


def test_grasp_on_empty_table_holds_nothing():
    with TabletopEnv() as env:
        env.load(one_block("cube", x=0.65, y=0.15), np.random.default_rng(0))
        obs = env.observe()
        i, j = world_to_pixel(0.40, -0.10, env.workspace)
        result = env.step(make_action("grasp", 0, i, j), obs.heightmaps.depth)
        assert result.grasped is None and not result.grasped_target
        assert env.target is not None


@pytest.mark.parametrize("r", [0, 3, 8, 13])
def test_push_moves_block_along_its_direction(r):
    theta = r * 2 * math.pi / 16
    with TabletopEnv() as env:
        env.load(one_block("cube"), np.random.default_rng(0))
        obs = env.observe()
        before = np.array(env.pose(env.target.body)[0])
        start = before[:2] - 0.06 * np.array([math.cos(theta), math.sin(theta)])
        i, j = world_to_pixel(start[0], start[1], env.workspace)
        env.step(make_action("push", r, i, j), obs.heightmaps.depth)
        moved = np.array(env.pose(env.target.body)[0]) - before
    along = moved[0] * math.cos(theta) + moved[1] * math.sin(theta)
    across = -moved[0] * math.sin(theta) + moved[1] * math.cos(theta)
    # fingers start 6 cm behind the centre: 0.10 m push minus ~3 cm of free travel
    assert 0.05 <= along <= 0.09, f"moved {along:.3f} m along the push"
    assert abs(across) <= 0.02, f"moved {across:.3f} m sideways"


def test_object_pushed_out_of_the_workspace_is_reported_and_removed():
    with TabletopEnv() as env:
        env.load(one_block("cube", x=0.70, y=0.0), np.random.default_rng(0))
        obs = env.observe()
        i, j = world_to_pixel(0.64, 0.0, env.workspace)
        result = env.step(make_action("push", 0, i, j), obs.heightmaps.depth)
        assert [a.kind for a in result.anomalies] == ["left_workspace"]
        assert env.target is None and result.valid


def test_heightmap_of_a_known_box_in_the_simulator():
    size = (0.06, 0.04, 0.05)
    scene = Scene(name="box", objects=[ObjectSpec(name="box", shape="cuboid", size=size, color=(0, 0, 1),
                                                  position=(0.5, 0.0, 0.026), target=True)])
    with TabletopEnv() as env:
        env.load(scene, np.random.default_rng(0))
        obs = env.observe()
        gt = env.truth()
    depth = obs.heightmaps.depth
    assert depth.max() == pytest.approx(0.05, abs=0.002)
    rows, cols = np.nonzero(depth > 0.04)
    assert abs((cols.max() - cols.min() + 1) - 30) <= 1      # 6 cm along x at 2 mm
    assert abs((rows.max() - rows.min() + 1) - 20) <= 1      # 4 cm along y
    visible = gt.seg_heightmap == gt.target_id
    assert abs(int(visible.sum()) - 600) <= 60
    assert gt.target_footprint[visible].mean() > 0.95


def test_the_hand_comes_down_from_just_above_the_clutter_and_lifts_a_grasp_clear():
    from iosg_cli.sim.primitives import free_height

    with TabletopEnv() as env:
        env.load(one_block("cube"), np.random.default_rng(0))
        cfg = env.config.primitives
        top = env.clutter_top()
        assert top == pytest.approx(DEFAULT_SIZES["cube"][2], abs=0.01)       # the cube's top face
        assert free_height(cfg, top) == pytest.approx(top + cfg.clearance)
        assert free_height(cfg, None) == free_height(cfg, 5.0) == cfg.approach_height
        obs = env.observe()
        pos = env.pose(env.target.body)[0]
        i, j = world_to_pixel(pos[0], pos[1], env.workspace)
        low = env.step(make_action("grasp", 0, i, j), obs.heightmaps.depth)
        assert low.grasped_target                                               # lifted above held_height
        assert low.outcome.details["free_height"] == pytest.approx(top + cfg.clearance)
        assert low.outcome.end[2] >= low.outcome.start[2] + cfg.lift - 0.005      # lifted clear of where it closed
        # coming down from the full approach height takes more steps for the same grasp
        env.load(one_block("cube"), np.random.default_rng(0))
        p = np.array(env.pose(env.target.body)[0])
        from iosg_cli.sim.primitives import grasp

        high = grasp(env.mover, p, 0.0, float(p[2]) * 2, list(env.objects), top=None)
        assert high.held_body == env.target.body
        assert low.outcome.sim_steps < high.sim_steps
