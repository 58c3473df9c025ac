"""Actions -> robot commands: the heights and directions of the conventions, and nothing unsafe ever planned."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from iosg_cli.real.calibration import Limits, ToolConfig, sim_calibration
from iosg_cli.real.drivers import UnsafeAction
from iosg_cli.real.motion import plan_command
from iosg_cli.types import Action, Primitive


def _box_map(height=0.05):
    hm = np.zeros((224, 224), np.float32)
    hm[100:130, 90:120] = height          # a 6 x 6 cm box, 5 cm tall
    return hm


def test_grasp_on_a_box_closes_below_its_top_in_the_robot_frame():
    cal = sim_calibration().with_table_height(0.1)
    cal = replace(cal, tool=ToolConfig(offset=(0.0, 0.0, 0.1), yaw_offset=0.0))
    cmd = plan_command(Action(Primitive.GRASP, 4, 115, 105), _box_map(), cal)
    x, y, z = cmd.position
    assert x == pytest.approx(0.276 + 105 * 0.002) and y == pytest.approx(-0.224 + 115 * 0.002)
    assert z == pytest.approx(0.05 - 0.03 + 0.1 + 0.1)        # top - grasp depth + table + tool offset
    assert cmd.yaw == pytest.approx(math.pi / 2) and cmd.length == 0.0 and cmd.depth == 0.03
    grips = [w.gripper for w in cmd.waypoints]
    assert grips == ["open", "close", "closed"]
    # free height: 3 cm above the box top; the lift at least 15 cm above the closing point
    assert cmd.waypoints[0].position[2] == pytest.approx(0.05 + 0.03 + 0.1 + 0.1)
    assert cmd.waypoints[2].position[2] == pytest.approx(0.02 + 0.15 + 0.1 + 0.1)


def test_push_starts_just_above_the_surface_and_moves_along_theta():
    cal = sim_calibration()
    cmd = plan_command(Action(Primitive.PUSH, 4, 80, 105), _box_map(), cal)    # theta = pi/2: towards +y
    assert cmd.position[2] == pytest.approx(0.01)                               # table: min push height
    np.testing.assert_allclose(cmd.direction, [0.0, 1.0], atol=1e-12)
    start, end = np.array(cmd.waypoints[1].position), np.array(cmd.waypoints[2].position)
    np.testing.assert_allclose(end - start, [0.0, 0.10, 0.0], atol=1e-12)
    assert cmd.yaw == pytest.approx(math.pi) or cmd.yaw == pytest.approx(-math.pi)   # broad side faces the push
    on_box = plan_command(Action(Primitive.PUSH, 0, 115, 105), _box_map(), cal)
    assert on_box.position[2] == pytest.approx(0.05 + 0.005)


def test_a_push_leaving_the_limits_is_refused():
    ws = sim_calibration().workspace
    cal = replace(sim_calibration(), limits=Limits(x=ws.x, y=ws.y))
    with pytest.raises(UnsafeAction) as err:
        plan_command(Action(Primitive.PUSH, 0, 100, 220), _box_map(), cal)       # 10 cm towards +x from the edge
    assert err.value.field == "limits.x" and "not sent" in str(err.value)
    plan_command(Action(Primitive.PUSH, 8, 100, 220), _box_map(), cal)          # the other way: fine


def test_pixels_outside_the_map_and_non_finite_heights_are_refused():
    cal = sim_calibration()
    with pytest.raises(UnsafeAction, match="outside"):
        plan_command(Action(Primitive.GRASP, 0, 300, 10), _box_map(), cal)
    bad = _box_map()
    bad[110, 100] = np.nan
    with pytest.raises(UnsafeAction, match="not finite"):
        plan_command(Action(Primitive.GRASP, 0, 110, 100), bad, cal)
    tall = _box_map(height=2.0)                                                   # a 2 m "object": above limits.z
    with pytest.raises(UnsafeAction, match="limits"):
        plan_command(Action(Primitive.PUSH, 0, 115, 100), tall, cal)
