"""The tcp-json robot against a loopback controller: a normal run, and each way a controller can fail."""

from __future__ import annotations

import os
import sys
import time

import pytest

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from support.tcp_controller import Controller, free_port  # noqa: E402

from iosg_cli.real.drivers import DriverContext, RobotCommand, RobotError, Waypoint  # noqa: E402
from iosg_cli.real.tcp_json import TcpJsonRobot  # noqa: E402


def _grasp(index: int = 0) -> RobotCommand:
    waypoints = (Waypoint((0.5, 0.0, 0.3), 0.25, "open"), Waypoint((0.5, 0.0, 0.02), 0.25, "close", "slow"),
                 Waypoint((0.5, 0.0, 0.3), 0.25, "closed"))
    return RobotCommand("grasp", (0.5, 0.0, 0.02), 0.25, (1.0, 0.0), 0.0, 0.01, 0.3, waypoints, index)


def _push(index: int = 0) -> RobotCommand:
    waypoints = (Waypoint((0.4, 0.1, 0.3), 0.0, "closed"), Waypoint((0.4, 0.1, 0.01), 0.0, "closed", "slow"),
                 Waypoint((0.5, 0.1, 0.01), 0.0, "closed", "slow"), Waypoint((0.5, 0.1, 0.3), 0.0, "closed"))
    return RobotCommand("push", (0.4, 0.1, 0.01), 0.0, (1.0, 0.0), 0.1, 0.0, 0.3, waypoints, index)


def _robot(controller: Controller, **options) -> TcpJsonRobot:
    return TcpJsonRobot(DriverContext(), port=controller.port, **options)


def test_normal_run_sends_commands_and_parses_replies():
    with Controller("normal", held=[False, True], extra={"detail": {"width": 0.031}}) as controller:
        robot = _robot(controller)
        assert robot.name == "tcp-json" and robot.controller["robot"] == "loopback"
        commands = [_push(0), _grasp(1), _grasp(2)]
        replies = [robot.execute(command) for command in commands]
        robot.stop()
        robot.close()
        robot.close()                                   # idempotent
        assert [r.held for r in replies] == [False, False, True]
        assert all(r.held_target is None for r in replies)
        assert replies[2].detail == {"width": 0.031}
        assert controller.wait_for("bye")
        hello, *sent, stop, bye = controller.messages()
    assert hello == {"type": "hello", "protocol": "iosg-tcp-json", "version": 1}
    assert sent == [{"type": c.kind, "id": i + 1, **c.to_dict()} for i, c in enumerate(commands)]
    assert sent[1]["waypoints"][1] == {"position": [0.5, 0.0, 0.02], "yaw": 0.25, "gripper": "close",
                                       "speed": "slow"}
    assert stop == {"type": "stop", "id": 4} and bye == {"type": "bye"}


def test_held_target_and_detail_pass_through():
    with Controller("normal", held=[True], extra={"held_target": True, "detail": {"object": "mug"}}) as controller:
        robot = _robot(controller)
        reply = robot.execute(_grasp())
        robot.close()
    assert reply.to_dict() == {"held": True, "held_target": True, "detail": {"object": "mug"}}


def test_silent_controller_times_out():
    with Controller("silent") as controller:
        robot = _robot(controller, timeout=0.5)
        start = time.monotonic()
        with pytest.raises(RobotError) as caught:
            robot.execute(_grasp(3))
        assert 0.4 < time.monotonic() - start < 2.0
        robot.stop()                                    # the connection is gone: returns at once
        with pytest.raises(RobotError, match="connection to the controller was lost after an earlier error"):
            robot.execute(_grasp())
        robot.close()
    error = caught.value
    assert "no reply within 0.5 s to grasp #3" in error.message
    assert error.source == f"robot tcp-json 127.0.0.1:{controller.port}" and error.fix


@pytest.mark.parametrize("garbage, problem", [
    ("this is not json", "not JSON"),
    ("[1, 2, 3]", "not a JSON object"),
    ('{"id": 7, "ok": true, "held": false}', "expected id 1, got 7"),
    ('{"id": 1, "ok": true}', 'no boolean "held"'),
    ('{"id": 1, "ok": true, "held": 1}', 'no boolean "held"'),
    ('{"id": 1, "ok": true, "held": true, "held_target": "yes"}', '"held_target" is not'),
    ('{"id": 1, "held": true}', 'no boolean "ok"'),
])
def test_malformed_reply(garbage, problem):
    with Controller("malformed", garbage=garbage) as controller:
        robot = _robot(controller, timeout=2.0)
        with pytest.raises(RobotError) as caught:
            robot.execute(_push())
        robot.stop()
        robot.close()
    assert caught.value.message.startswith("malformed reply to push #0")
    assert problem in caught.value.message and repr(garbage) in caught.value.message


def test_overlong_reply_is_malformed_and_quoted_briefly():
    with Controller("malformed", garbage="x" * ((1 << 20) + 10)) as controller:
        robot = _robot(controller, timeout=2.0)
        with pytest.raises(RobotError) as caught:
            robot.execute(_push())
        robot.close()
    assert "over 1 MiB" in caught.value.message and len(caught.value.message) < 400


def test_refused_command_names_the_controllers_reason_and_keeps_the_connection():
    with Controller("refuses") as controller:
        robot = _robot(controller)
        with pytest.raises(RobotError) as caught:
            robot.execute(_grasp(5))
        robot.stop()
        robot.close()
        assert controller.wait_for("bye")
        assert [m["type"] for m in controller.messages()] == ["hello", "grasp", "stop", "bye"]
    assert "the controller refused grasp #5: outside joint limits" in caught.value.message


def test_refused_connection():
    port = free_port()
    with pytest.raises(RobotError) as caught:
        TcpJsonRobot(DriverContext(), port=port, connect_timeout=1.0)
    error = caught.value
    assert error.message.startswith(f"cannot connect to the controller at 127.0.0.1:{port}")
    assert error.source == f"robot tcp-json 127.0.0.1:{port}" and "start the controller" in error.fix


def test_refused_hello():
    with Controller(hello={"ok": False, "error": "unsupported version 1"}) as controller:
        with pytest.raises(RobotError, match="refused the hello: unsupported version 1"):
            _robot(controller)


@pytest.mark.parametrize("reset", [False, True])
def test_controller_closing_mid_run(reset):
    with Controller("closes", close_after=2, reset=reset) as controller:
        robot = _robot(controller, timeout=2.0)
        robot.execute(_push(0))
        robot.execute(_grasp(1))
        with pytest.raises(RobotError) as caught:
            robot.execute(_grasp(2))
        robot.stop()                                    # after the fault: must not raise
        robot.close()
        assert len(controller.messages("grasp")) == 2
    assert caught.value.message.startswith("the controller closed the connection")
    assert "grasp #2" in caught.value.message


def test_stop_never_raises_when_the_controller_is_silent_or_gone():
    with Controller("silent") as controller:
        robot = _robot(controller)
        start = time.monotonic()
        robot.stop()                                    # no answer to stop: gives up after about 2 s
        assert time.monotonic() - start < 3.0
        robot.stop()
        robot.close()
    with Controller("normal") as controller:
        robot = _robot(controller)
    robot.stop()                                        # the controller is gone
    robot.close()
