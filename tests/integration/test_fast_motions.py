"""Motions that skip the steps where nothing happens: same outcomes as the full motions, fewer steps."""

import math

import numpy as np
import pytest

from iosg_cli.geometry import make_action, world_to_pixel
from iosg_cli.scene.schema import ObjectSpec, Scene
from iosg_cli.sim.env import DEFAULT_RESIDUAL, SimConfig, TabletopEnv
from iosg_cli.sim.shapes import DEFAULT_SIZES
from iosg_cli.types import Primitive


def blocks(*placed):
    """A scene of cubes at (x, y) (the first is the target)."""
    h = DEFAULT_SIZES["cube"][2] / 2 + 0.002
    return Scene(name="cubes", objects=[ObjectSpec(name=f"cube{k}", shape="cube", color=(1, 0, 0) if k == 0 else None,
                                                   position=(x, y, h), target=k == 0)
                                        for k, (x, y) in enumerate(placed)])


def test_settle_stops_at_the_first_check_once_everything_rests_and_not_before():
    with TabletopEnv() as env:
        env.load(blocks((0.5, 0.0)), np.random.default_rng(0), reference=False)
        assert env.settle(1.5) == 24                               # at rest: the first check after 24 steps
        body = env.target.body
        pos, quat = env.pose(body)
        env.p.resetBasePositionAndOrientation(body, [pos[0], pos[1], pos[2] + 0.05], quat)    # dropped from 5 cm
        steps = env.settle(1.5)
        assert 24 < steps < int(1.5 / env.config.time_step)
        assert steps % env.config.settle_check == 0 and env._at_rest()
        assert env.pose(body)[0][2] == pytest.approx(pos[2], abs=0.003)


def _push_cube(config, r):
    theta = r * 2 * math.pi / 16
    with TabletopEnv(config) as env:
        env.load(blocks((0.5, 0.0)), np.random.default_rng(0), reference=False)
        obs = env.observe()
        before = np.array(env.pose(env.target.body)[0])
        start = before[:2] - 0.06 * np.array([math.cos(theta), math.sin(theta)])
        i, j = world_to_pixel(start[0], start[1], env.workspace)
        result = env.step(make_action("push", r, i, j), obs.heightmaps.depth)
        moved = np.array(env.pose(env.target.body)[0]) - before
    return moved, result.outcome.sim_steps


@pytest.mark.parametrize("r", [0, 5])
def test_a_push_moves_a_block_as_the_full_motion_does_in_fewer_steps(r):
    theta = r * 2 * math.pi / 16
    fast, fast_steps = _push_cube(SimConfig(), r)
    full, full_steps = _push_cube(SimConfig.every_step(), r)
    along = fast[0] * math.cos(theta) + fast[1] * math.sin(theta)
    assert 0.05 <= along <= 0.09                                    # about the push length less the free travel
    assert np.linalg.norm(fast[:2] - full[:2]) < 0.005
    assert fast_steps < full_steps - 40


def _grasp_cube(config):
    with TabletopEnv(config) as env:
        env.load(blocks((0.5, 0.0), (0.5, 0.09)), np.random.default_rng(0), reference=False)
        obs = env.observe()
        pos = env.pose(env.target.body)[0]
        i, j = world_to_pixel(pos[0], pos[1], env.workspace)
        result = env.step(make_action("grasp", 0, i, j), obs.heightmaps.depth)
        other = np.array(env.pose(env.object_by_name("cube1").body)[0])
    return result, other


def test_a_grasp_holds_a_block_as_the_full_motion_does_in_fewer_steps():
    fast, other_fast = _grasp_cube(SimConfig())
    full, other_full = _grasp_cube(SimConfig.every_step())
    assert fast.grasped_target and full.grasped_target
    assert fast.outcome.sim_steps < 0.8 * full.outcome.sim_steps
    assert np.linalg.norm(other_fast - other_full) < 0.001            # the neighbour was left alone in both


def test_an_empty_handed_lift_is_travel_and_a_holding_one_is_simulated_to_the_end():
    from iosg_cli.sim.primitives import grasp

    with TabletopEnv() as env:
        env.load(blocks((0.5, 0.0)), np.random.default_rng(0), reference=False)
        mover, cfg, target = env.mover, env.config.primitives, env.target.body
        pos = np.array(env.pose(target)[0])
        lift_steps = int(cfg.lift / cfg.lift_speed / env.config.time_step)
        with env.lookahead():
            empty = grasp(mover, [0.35, 0.1, 0.0], 0.0, 0.0, list(env.objects), env.clutter_top())
            assert empty.held_body is None and not mover.g.opening() > 0.002
            assert empty.end[2] == pytest.approx(empty.start[2] + cfg.lift)     # where the full lift ends
            assert mover.g.tcp()[2] == pytest.approx(empty.end[2], abs=1e-6)
            assert empty.sim_steps < lift_steps
        with env.lookahead():
            held = grasp(mover, pos, 0.0, DEFAULT_SIZES["cube"][2], list(env.objects), env.clutter_top())
            assert held.held_body == target and held.sim_steps > lift_steps + 10
            assert env.pose(target)[0][2] > cfg.held_height


def test_the_descent_starts_just_above_what_lies_under_the_hand():
    with TabletopEnv() as env:
        env.load(blocks((0.5, 0.0)), np.random.default_rng(0), reference=False)
        mover, buffer = env.mover, env.config.primitives.approach_buffer
        top = env.pose(env.target.body)[0][2] + DEFAULT_SIZES["cube"][2] / 2
        mover.teleport([0.35, 0.1, 0.3], 0.0, 0.0)
        assert mover.free_start(np.array([0.35, 0.1, 0.01]), 0.3, buffer) == pytest.approx(0.01 + buffer)   # free
        mover.teleport([0.5, 0.0, 0.3], 0.0, 0.0)
        start = mover.free_start(np.array([0.5, 0.0, 0.01]), 0.3, buffer)        # closed fingers over the cube
        assert start == pytest.approx(top + buffer, abs=0.003)
        # open fingers straddle the cube (4 cm between 8 cm fingers) and the palm is higher than its top
        mover.teleport([0.5, 0.0, 0.3], 0.0, 0.08)
        assert mover.free_start(np.array([0.5, 0.0, 0.01]), 0.3, buffer) == pytest.approx(0.01 + buffer)
        # never above where the descent would have started
        assert mover.free_start(np.array([0.5, 0.0, 0.01]), 0.02, buffer) <= 0.02


def _descent(config, x):
    """The TCP after every step of a grasp's descent onto (x = 0.5) or beside (0.4) a cube, and the steps."""
    from iosg_cli.sim.primitives import _descend

    with TabletopEnv(config) as env:
        env.load(blocks((0.5, 0.0)), np.random.default_rng(0), reference=False)
        mover, track = env.mover, []
        step = mover.step

        def tracking(n=1):
            step(n)
            track.append(mover.g.tcp())

        mover.step = tracking
        blocked = _descend(mover, np.array([x, 0.0, 0.01]), 0.2, 0.0, 0.0, list(env.objects))
    return np.array(track), blocked


@pytest.mark.parametrize("x", [0.5, 0.4])
def test_a_descent_skips_its_free_steps_and_goes_on_exactly_as_the_full_one(x):
    from dataclasses import replace

    full_config = SimConfig.every_step()
    skipping = replace(full_config, primitives=replace(full_config.primitives,
                                                       approach_buffer=SimConfig().primitives.approach_buffer))
    fast, fast_blocked = _descent(skipping, x)
    full, full_blocked = _descent(full_config, x)
    assert fast_blocked == full_blocked == (x == 0.5)               # the closed fingers land on the cube
    assert len(fast) < len(full) - 30
    tail = full[-len(fast):]
    # the same hand positions at the same steps until it touches the cube (then the cube's own last sub-mm of
    # settling, which the full descent left it time for, shows)
    free = 15 if x == 0.5 else len(fast)
    np.testing.assert_allclose(fast[:free], tail[:free], atol=1e-9)
    np.testing.assert_allclose(fast, tail, atol=1e-3)


def test_the_fingers_stop_closing_once_still():
    with TabletopEnv() as env:
        env.load(blocks((0.5, 0.0)), np.random.default_rng(0), reference=False)
        mover, cfg = env.mover, env.config.primitives
        full = int(cfg.close_time / env.config.time_step)
        for x, expected in ((0.5, 0.04), (0.35, 0.0)):                # on the cube, then on nothing
            mover.teleport([x, 0.0, 0.012], 0.0, env.config.hand.max_opening)
            steps = mover.steps
            mover.set_opening(0.0, cfg.close_time, until_still=True)
            assert mover.steps - steps < full * 0.6
            assert mover.g.opening() == pytest.approx(expected, abs=0.003)


def test_motions_solve_to_the_motion_residual_and_leave_the_default_behind():
    with TabletopEnv() as env:
        env.load(blocks((0.5, 0.0)), np.random.default_rng(0), reference=False)
        calls = []
        set_parameter = env.p.setPhysicsEngineParameter

        def recording(**kwargs):
            calls.append(kwargs.get("solverResidualThreshold"))
            return set_parameter(**kwargs)

        env.p.setPhysicsEngineParameter = recording
        pos = env.pose(env.target.body)[0]
        before = {b: env.pose(b) for b in env.objects}
        with env.lookahead():
            env.execute(Primitive.PUSH, [pos[0] - 0.05, pos[1], 0.0], 0.0, 0.0)
            env.settle(1.0)
            assert env._in_motion
        assert calls == [env.config.motion_residual, DEFAULT_RESIDUAL] and not env._in_motion
        assert {b: env.pose(b) for b in env.objects} == before          # the try is undone exactly
        obs = env.observe()
        i, j = world_to_pixel(pos[0] - 0.05, pos[1], env.workspace)
        env.step(make_action("push", 0, i, j), obs.heightmaps.depth)
        assert calls[2:] == [env.config.motion_residual, DEFAULT_RESIDUAL] and not env._in_motion


def _push_after_a_try(config, tried: bool) -> np.ndarray:
    """Where the objects end after a push, with or without a push tried and undone before it."""
    with TabletopEnv(config) as env:
        env.load(blocks((0.5, 0.0), (0.56, 0.0)), np.random.default_rng(0), reference=False)
        pos = np.array(env.pose(env.target.body)[0])
        if tried:
            with env.lookahead():
                env.execute(Primitive.PUSH, [pos[0] - 0.05, pos[1], 0.0], 0.0, 0.0)
                env.settle(1.0)
                assert np.array(env.pose(env.target.body)[0])[0] - pos[0] > 0.045
            back = pos[0] - 0.02                    # behind the target: where the pushed target no longer is
            hit = env.p.rayTest([back, pos[1], 0.3], [back, pos[1], -0.01])[0][0]
            assert hit == env.target.body          # rays find the target where the lookahead put it back
        obs = env.observe()
        i, j = world_to_pixel(pos[0] - 0.05, pos[1] + 0.01, env.workspace)
        env.step(make_action("push", 0, i, j), obs.heightmaps.depth)
        return np.array([env.pose(body)[0] for body in sorted(env.objects)])


def test_a_try_undone_leaves_no_trace_in_the_motions_after_it():
    np.testing.assert_array_equal(_push_after_a_try(SimConfig(), True), _push_after_a_try(SimConfig(), False))


def test_the_cheaper_undo_puts_poses_back_and_refuses_a_changed_world():
    from iosg_cli.errors import SimulationError

    config = SimConfig(bullet_save_state=False)
    assert np.abs(_push_after_a_try(config, True) - _push_after_a_try(config, False)).max() < 0.01
    with TabletopEnv(config) as env:
        env.load(blocks((0.5, 0.0), (0.56, 0.0)), np.random.default_rng(0), reference=False)
        with pytest.raises(SimulationError, match="added or removed"):
            with env.lookahead():
                env.remove(env.target.body)


def test_the_free_descent_response_does_not_depend_on_the_solver_settings(tmp_path):
    from iosg_cli.sim.client import direct_client
    from iosg_cli.sim.gripper import JOINT_Z, Gripper, HandConfig, descent_response

    hand = HandConfig()
    reference = descent_response(hand, SimConfig().time_step, tmp_path, steps=40)
    client = direct_client()                   # the same descent at the motions' solver settings
    try:
        client.setGravity(0, 0, -9.81)
        client.setPhysicsEngineParameter(fixedTimeStep=SimConfig().time_step, numSolverIterations=60,
                                         solverResidualThreshold=3e-5)
        g = Gripper(client, hand, tmp_path)
        g.teleport([0.0, 0.0, 1.0], 0.0, hand.max_opening)
        rows = []
        for k in range(1, 41):
            g.hold([0.0, 0.0, 1.0 - 0.001 * k], 0.0, hand.max_opening)
            client.stepSimulation()
            z, v = client.getJointState(g.body, JOINT_Z)[:2]
            rows.append(((z - (1.0 - 0.001 * k)) / 0.001, v / 0.001))
    finally:
        client.disconnect()
    assert np.abs(reference[-1]).max() > 1.0          # the hand lags behind its command
    np.testing.assert_allclose(np.array(rows), reference, rtol=0, atol=1e-9)
