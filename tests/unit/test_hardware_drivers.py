"""Hardware drivers without hardware: missing extras, the top-down orientation, and fakes of the libraries."""

from __future__ import annotations

import math
import sys
import types

import numpy as np
import pytest
from dataclasses import replace

from iosg_cli.errors import IosgError
from iosg_cli.real import hardware
from iosg_cli.real.drivers import CameraError, DriverContext, RobotCommand, RobotError, Waypoint
from iosg_cli.real.hardware import (FrankaRobot, RealSenseCamera, URRobot, fold_yaw, require_extra,
                                    top_down_matrix, top_down_quaternion, top_down_rotvec)


def _arm_context() -> DriverContext:
    """A context whose calibration has the home and drop poses real arms need."""
    from iosg_cli.real.calibration import Poses, sim_calibration

    return DriverContext(calibration=replace(sim_calibration(), poses=Poses((0.3, 0.35, 0.3), (0.5, 0.3, 0.1))))


def test_arms_need_home_and_drop_poses(monkeypatch):
    from iosg_cli.real.calibration import sim_calibration

    monkeypatch.setitem(sys.modules, "franky", _fake_franky([], 0.0))
    with pytest.raises(IosgError, match="poses.home and poses.drop"):
        FrankaRobot(DriverContext(calibration=sim_calibration()), host="172.16.0.2")


@pytest.mark.parametrize("make, modules, extra", [
    (lambda: RealSenseCamera(DriverContext()), ["pyrealsense2"], "realsense"),
    (lambda: FrankaRobot(DriverContext(), host="172.16.0.2"), ["franky"], "franka"),
    (lambda: URRobot(DriverContext(), host="192.168.1.10"), ["rtde_control", "rtde_receive", "rtde_io"], "ur"),
])
def test_missing_library_names_the_extra(monkeypatch, make, modules, extra):
    for module in modules:
        monkeypatch.setitem(sys.modules, module, None)        # makes the import fail even if installed
    with pytest.raises(IosgError) as caught:
        make()
    assert f"pip install -e '.[{extra}]'" in str(caught.value)
    assert "which is not installed" in caught.value.message


def test_missing_native_library(monkeypatch):
    def fail(name):
        raise OSError("libusb-1.0.so.0: cannot open shared object file")
    monkeypatch.setattr(hardware.importlib, "import_module", fail)
    with pytest.raises(IosgError, match="libusb") as caught:
        require_extra("pyrealsense2", "realsense", "pyrealsense2", "realsense camera")
    assert caught.value.fix == "pip install pyrealsense2 (or, in the iosg checkout: pip install -e '.[realsense]')"


def _quaternion_matrix(x, y, z, w) -> np.ndarray:
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _rotvec_matrix(rotvec) -> np.ndarray:
    angle = float(np.linalg.norm(rotvec))
    k = np.asarray(rotvec) / angle
    cross = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * cross + (1 - math.cos(angle)) * cross @ cross


@pytest.mark.parametrize("yaw", [0.0, 0.3, math.pi / 2, -1.2, 2.5, math.pi])
def test_top_down_orientation(yaw):
    expected_x = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    for matrix in (_quaternion_matrix(*top_down_quaternion(yaw)), _rotvec_matrix(top_down_rotvec(yaw)),
                   top_down_matrix(yaw)):
        np.testing.assert_allclose(matrix[:, 2], [0.0, 0.0, -1.0], atol=1e-12)
        np.testing.assert_allclose(matrix[:, 0], expected_x, atol=1e-12)
        np.testing.assert_allclose(matrix @ matrix.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(matrix) == pytest.approx(1.0)
    assert np.linalg.norm(top_down_quaternion(yaw)) == pytest.approx(1.0)


@pytest.mark.parametrize("yaw, folded", [(0.0, 0.0), (1.0, 1.0), (2.5, 2.5 - math.pi), (-2.0, -2.0 + math.pi),
                                         (math.pi / 2, math.pi / 2), (-math.pi / 2, math.pi / 2),
                                         (7.0, 7.0 - 2 * math.pi)])
def test_fold_yaw(yaw, folded):
    assert fold_yaw(yaw) == pytest.approx(folded)


# -- fakes of the libraries: the drivers' own logic, not the libraries' APIs ------------------------

def _grasp() -> RobotCommand:
    waypoints = (Waypoint((0.5, 0.0, 0.3), 0.4, "open"), Waypoint((0.5, 0.0, 0.02), 0.4, "close", "slow"),
                 Waypoint((0.5, 0.0, 0.3), 0.4, "closed"))
    return RobotCommand("grasp", (0.5, 0.0, 0.02), 0.4, (1.0, 0.0), 0.0, 0.01, 0.3, waypoints, 1)


def _push() -> RobotCommand:
    waypoints = (Waypoint((0.4, 0.1, 0.3), 0.0, "closed"), Waypoint((0.4, 0.1, 0.01), 0.0, "closed", "slow"),
                 Waypoint((0.5, 0.1, 0.01), 0.0, "closed", "slow"))
    return RobotCommand("push", (0.4, 0.1, 0.01), 0.0, (1.0, 0.0), 0.1, 0.0, 0.3, waypoints, 0)


def _fake_franky(log: list, width: float, fail_move: bool = False) -> types.ModuleType:
    franky = types.ModuleType("franky")

    class Robot:
        relative_dynamics_factor = 1.0

        def __init__(self, host):
            log.append(("robot", host))

        def recover_from_errors(self):
            pass

        def move(self, motion):
            if fail_move:
                raise RuntimeError("libfranka: Move command aborted: motion aborted by reflex! [cartesian_reflex]")
            log.append(("move", motion.pose.translation, motion.pose.quaternion, self.relative_dynamics_factor))

        def stop(self):
            log.append(("stop",))

    class Gripper:
        def __init__(self, host):
            self.width = 0.08

        def move(self, target, speed):
            log.append(("gripper", target))
            self.width = target
            return True

        def grasp(self, target, speed, force, epsilon_outer):
            log.append(("grasp", force, epsilon_outer))
            self.width = width
            return True

    franky.Robot, franky.Gripper = Robot, Gripper
    franky.Affine = lambda translation, quaternion: types.SimpleNamespace(translation=tuple(translation),
                                                                          quaternion=tuple(quaternion))
    franky.CartesianMotion = lambda pose: types.SimpleNamespace(pose=pose)
    return franky


@pytest.mark.parametrize("width, held", [(0.03, True), (0.0, False)])
def test_franka_executes_waypoints(monkeypatch, width, held):
    log: list = []
    monkeypatch.setitem(sys.modules, "franky", _fake_franky(log, width))
    robot = FrankaRobot(_arm_context(), host="172.16.0.2", speed=0.2, grasp_force=30.0)
    reply = robot.execute(_grasp())
    robot.stop()
    assert reply.held is held and reply.held_target is None and reply.detail["gripper_width"] == width
    kinds = [entry[0] for entry in log]
    assert kinds == ["robot", "gripper", "move", "move", "grasp", "move", "stop"]
    moves = [entry for entry in log if entry[0] == "move"]
    assert [m[1] for m in moves] == [(0.5, 0.0, 0.3), (0.5, 0.0, 0.02), (0.5, 0.0, 0.3)]
    assert [m[3] for m in moves] == pytest.approx([0.2, 0.1, 0.2])
    # the Franka Hand's fingers slide along the flange's y axis: the flange turns a quarter more than the jaws' yaw
    assert moves[0][2] == pytest.approx(top_down_quaternion(fold_yaw(0.4 + math.pi / 2)))
    assert log[1] == ("gripper", 0.08) and log[4] == ("grasp", 30.0, 0.08)


def test_franka_error_becomes_robot_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "franky", _fake_franky([], 0.0, fail_move=True))
    robot = FrankaRobot(_arm_context(), host="172.16.0.2")
    with pytest.raises(RobotError, match="grasp #1 failed: libfranka: Move command aborted") as caught:
        robot.execute(_grasp())
    assert caught.value.source == "robot franka 172.16.0.2"
    robot.stop()
    robot.close()


def _fake_rtde(monkeypatch, log: list, held_state: bool = True, move_ok: bool = True) -> None:
    class Control:
        def __init__(self, host):
            log.append(("control", host))

        def moveL(self, pose, speed, acceleration):
            log.append(("moveL", tuple(pose), speed))
            return move_ok

        def stopL(self):
            log.append(("stopL",))

    class Receive:
        def __init__(self, host):
            pass

        def getDigitalInState(self, index):
            log.append(("in", index))
            return held_state

    class IO:
        def __init__(self, host):
            pass

        def setToolDigitalOut(self, index, state):
            log.append(("out", index, state))

    for name, attribute, cls in (("rtde_control", "RTDEControlInterface", Control),
                                 ("rtde_receive", "RTDEReceiveInterface", Receive),
                                 ("rtde_io", "RTDEIOInterface", IO)):
        module = types.ModuleType(name)
        setattr(module, attribute, cls)
        monkeypatch.setitem(sys.modules, name, module)


def test_ur_executes_waypoints_and_reads_held(monkeypatch):
    log: list = []
    _fake_rtde(monkeypatch, log)
    robot = URRobot(_arm_context(), host="192.168.1.10", speed=0.2, gripper_output=1, held_input=17,
                    gripper_wait=0.0)
    reply = robot.execute(_grasp())
    robot.stop()
    robot.close()
    assert reply.held is True and reply.held_target is None
    assert [entry[0] for entry in log] == ["control", "out", "moveL", "moveL", "out", "moveL", "in", "stopL"]
    assert log[1] == ("out", 1, False) and log[4] == ("out", 1, True) and log[6] == ("in", 17)
    pose = log[2][1]
    assert pose[:3] == (0.5, 0.0, 0.3) and pose[3:] == pytest.approx(top_down_rotvec(0.4))
    assert [log[2][2], log[3][2]] == pytest.approx([0.2, 0.1])


def test_ur_without_held_input_says_it_cannot_tell(monkeypatch):
    log: list = []
    _fake_rtde(monkeypatch, log)
    robot = URRobot(_arm_context(), host="192.168.1.10", gripper_wait=0.0)
    assert robot.execute(_grasp()).to_dict() == {"held": False, "held_target": None,
                                                 "detail": {"held_unknown": True}}
    assert robot.execute(_push()).to_dict() == {"held": False, "held_target": None, "detail": {}}


def test_ur_failed_move(monkeypatch):
    _fake_rtde(monkeypatch, [], move_ok=False)
    robot = URRobot(_arm_context(), host="192.168.1.10", gripper_wait=0.0)
    with pytest.raises(RobotError, match=r"push #0: moveL to \[0.4, 0.1, 0.3,"):
        robot.execute(_push())


def _fake_realsense(monkeypatch, frames_left: int = 100) -> dict:
    rs = types.ModuleType("pyrealsense2")
    rs.stream = types.SimpleNamespace(color="color", depth="depth")
    rs.format = types.SimpleNamespace(rgb8="rgb8", z16="z16")
    state = {"left": frames_left}

    class Config:
        def enable_device(self, serial):
            state["serial"] = serial

        def enable_stream(self, *args):
            state.setdefault("streams", []).append(args)

    intr = types.SimpleNamespace(width=4, height=3, fx=600.0, fy=601.0, ppx=2.0, ppy=1.5)
    profile = types.SimpleNamespace(
        get_device=lambda: types.SimpleNamespace(
            first_depth_sensor=lambda: types.SimpleNamespace(get_depth_scale=lambda: 0.001)),
        get_stream=lambda stream: types.SimpleNamespace(
            as_video_stream_profile=lambda: types.SimpleNamespace(get_intrinsics=lambda: intr)))
    image = types.SimpleNamespace(get_data=lambda: np.full((3, 4, 3), 7, np.uint8))
    depth = types.SimpleNamespace(get_data=lambda: np.full((3, 4), 500, np.uint16))
    frameset = types.SimpleNamespace(get_color_frame=lambda: image, get_depth_frame=lambda: depth,
                                     get_timestamp=lambda: 1500.0)

    class Pipeline:
        def start(self, config):
            return profile

        def wait_for_frames(self, timeout_ms):
            state["left"] -= 1
            if state["left"] < 0:
                raise RuntimeError(f"Frame didn't arrive within {timeout_ms}")
            return frameset

        def stop(self):
            state["stopped"] = True

    rs.config, rs.pipeline = Config, Pipeline
    rs.align = lambda stream: types.SimpleNamespace(process=lambda frames: frames)
    monkeypatch.setitem(sys.modules, "pyrealsense2", rs)
    return state


def test_realsense_capture(monkeypatch):
    state = _fake_realsense(monkeypatch, frames_left=4)
    camera = RealSenseCamera(DriverContext(), serial="123", width=4, height=3, warmup=2)
    assert state["serial"] == "123" and state["left"] == 2
    assert camera.intrinsics().to_dict() == {"width": 4, "height": 3, "fx": 600.0, "fy": 601.0, "cx": 2.0,
                                             "cy": 1.5}
    frame = camera.capture()
    assert frame.rgb.shape == (3, 4, 3) and frame.depth.dtype == np.float32
    assert frame.depth[0, 0] == pytest.approx(0.5) and frame.timestamp == pytest.approx(1.5)
    camera.capture()
    with pytest.raises(CameraError, match="no frame within 5000 ms") as caught:
        camera.capture()
    assert "USB cable" in caught.value.fix and caught.value.source == "camera realsense 123"
    camera.close()
    camera.close()
    assert state["stopped"]
