"""Driver plumbing: options, the dry-run robot's answers, the registries, projection into the image."""

from __future__ import annotations

import numpy as np
import pytest

from iosg_cli.errors import IosgError
from iosg_cli.real.drivers import DriverContext, RobotCommand, RobotError, parse_options
from iosg_cli.real.replay import DryRunRobot


def _grasp(index=0):
    return RobotCommand("grasp", (0.5, 0.0, 0.02), 0.3, (1.0, 0.0), 0.0, 0.03, 0.3, (), index)


def _push(index=0):
    return RobotCommand("push", (0.5, 0.0, 0.02), 0.3, (1.0, 0.0), 0.1, 0.0, 0.3, (), index)


def test_options_parse_as_yaml_scalars():
    assert parse_options(["host=172.16.0.2", "port=5555", "timeout=1.5", "report_target=false", "path=a=b"],
                         "--robot-opt") == {"host": "172.16.0.2", "port": 5555, "timeout": 1.5,
                                            "report_target": False, "path": "a=b"}
    with pytest.raises(IosgError, match="is not key=value"):
        parse_options(["host"], "--robot-opt")


def test_dry_run_scripted_answers_and_the_operator():
    said = []
    robot = DryRunRobot(DriverContext(say=said.append), answers="o,t")
    assert robot.execute(_push()).held is False                  # pushes need no answer
    first, second = robot.execute(_grasp(1)), robot.execute(_grasp(2))
    assert (first.held, first.held_target) == (True, False) and (second.held, second.held_target) == (True, True)
    assert len(said) == 3 and said[0].startswith("dry-run push 0")
    with pytest.raises(RobotError, match="ran out"):
        robot.execute(_grasp(3))
    questions = []
    asked = DryRunRobot(DriverContext(say=lambda t: None, ask=lambda q: questions.append(q) or
                                      ("maybe" if len(questions) == 1 else "n")))
    reply = asked.execute(_grasp())
    assert reply.held is False and len(questions) == 2                # an unknown answer is asked again
    with pytest.raises(RobotError, match="no operator"):
        DryRunRobot(DriverContext(say=lambda t: None)).execute(_grasp())
    with pytest.raises(IosgError, match="unknown answer 'y'"):
        DryRunRobot(DriverContext(), answers="t,y")


def test_registries_list_the_built_in_drivers_and_check_options():
    from iosg_cli.real.registry import CAMERAS, ROBOTS, create_driver

    assert {"sim", "replay", "realsense"} <= set(CAMERAS.names())
    assert {"sim", "dry-run", "tcp-json", "franka", "ur"} <= set(ROBOTS.names())
    with pytest.raises(IosgError, match="did you mean 'dry-run'"):
        ROBOTS.get("dryrun")
    with pytest.raises(IosgError, match="has no option 'hots'") as err:
        create_driver(ROBOTS, "tcp-json", DriverContext(), {"hots": "x"})
    assert "host" in str(err.value)


def test_world_to_image_inverts_depth_to_points():
    from iosg_cli.geometry import depth_to_points, world_to_image
    from iosg_cli.sim.camera import CameraSpec

    cam = CameraSpec().info()
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.5, 0.8, size=(cam.height, cam.width)).astype(np.float32)
    pts = depth_to_points(depth, cam)
    uv, z = world_to_image(pts, cam)
    v, u = np.divmod(np.arange(depth.size), cam.width)
    np.testing.assert_allclose(uv[:, 0], u, atol=2e-3)
    np.testing.assert_allclose(uv[:, 1], v, atol=2e-3)
    np.testing.assert_allclose(z, depth.reshape(-1), atol=1e-5)


def test_values_with_a_leading_zero_stay_text():
    assert parse_options(["serial=017322070117", "path=0123", "port=0", "speed=0.5"], "--camera-opt") == {
        "serial": "017322070117", "path": "0123", "port": 0, "speed": 0.5}
