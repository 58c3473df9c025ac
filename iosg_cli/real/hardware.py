"""Drivers for real hardware through optional extras: a RealSense camera, a Franka arm, a UR arm.

Each driver imports its library only when constructed (``require_extra``), so iosg installs and runs
without them: ``pip install -e '.[realsense]'`` (or ``[franka]``, ``[ur]``) in the checkout adds one.
The arms need the calibration's ``poses.home`` (out of the camera's view) and ``poses.drop``.

The arms execute ``RobotCommand.waypoints`` in order as straight Cartesian moves of the tool centre
point, the hand pointing straight down (rotation Rz(a) Rx(pi)): for the UR, a = the waypoint's yaw, so
the tool's x axis is the jaw axis (``tool.yaw_offset`` in the calibration corrects another mounting);
for the Franka Hand, whose fingers slide along the flange's y axis, a = yaw + pi/2. A parallel-jaw hand
is symmetric, so a is folded into (-pi/2, pi/2] to spare the wrist. The tool centre point is the one configured on the robot (Franka Desk's end effector, the UR
pendant's TCP), which the calibration must match. Fingers: before a waypoint whose ``gripper`` is
``open`` the hand opens, before one that is ``closed`` it closes (if open), and after reaching a
``close`` waypoint it grasps; whether something is held is read at the end of the command if the hand
is still closed on it.
"""

from __future__ import annotations

import importlib
import math
import time

import numpy as np

from iosg_cli.errors import IosgError
from iosg_cli.real.drivers import (CameraError, DriverContext, Frame, Intrinsics, RobotCommand, RobotError,
                                   RobotReply, Waypoint)

SLOW = 0.5                  # speed factor of "slow" waypoints (contact moves)
MIN_HELD_WIDTH = 0.002      # metres between the Franka's fingers above which something is held


def install_hint(extra: str, package: str) -> str:
    return f"pip install {package} (or, in the iosg checkout: pip install -e '.[{extra}]')"


def require_extra(module: str, extra: str, package: str, what: str):
    """Import ``module`` or raise an IosgError telling which extra installs it."""
    try:
        return importlib.import_module(module)
    except ImportError:
        raise IosgError(f"the {what} driver needs {package}, which is not installed", source=f"{what} driver",
                        fix=install_hint(extra, package)) from None
    except OSError as exc:         # the Python package is there but its native library is not
        raise IosgError(f"the {what} driver needs {package}, which is not installed ({exc})",
                        source=f"{what} driver", fix=install_hint(extra, package)) from exc


def require_poses(context: DriverContext, what: str) -> None:
    """A real arm needs the calibration's home pose (out of the camera's view) and drop pose."""
    poses = getattr(getattr(context, "calibration", None), "poses", None)
    missing = [name for name in ("home", "drop") if poses is None or getattr(poses, name) is None]
    if missing:
        source = getattr(context.calibration, "source", "--calibration")
        raise IosgError(f"the {what} driver needs poses.{' and poses.'.join(missing)} in the calibration",
                        source=source, field="poses",
                        fix="add poses: {home: [x, y, z] (out of the camera's view), drop: [x, y, z] (beside the "
                            "workspace, where objects that are not the target are put down)}")


# -- orientation ------------------------------------------------------------------------------------

def fold_yaw(yaw: float) -> float:
    """``yaw`` moved by a multiple of pi into (-pi/2, pi/2]: the same grasp for a parallel-jaw hand."""
    folded = math.remainder(float(yaw), math.pi)
    return math.pi / 2 if math.isclose(folded, -math.pi / 2) else folded


def top_down_matrix(yaw: float) -> np.ndarray:
    """Rz(yaw) @ Rx(pi): the tool's z axis points down, its x axis along ``yaw``."""
    c, s = math.cos(yaw), math.sin(yaw)
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return rz @ np.diag([1.0, -1.0, -1.0])


def top_down_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """The quaternion (x, y, z, w) of ``top_down_matrix(yaw)``: a half turn about (cos yaw/2, sin yaw/2, 0)."""
    return (math.cos(yaw / 2), math.sin(yaw / 2), 0.0, 0.0)


def top_down_rotvec(yaw: float) -> tuple[float, float, float]:
    """The rotation vector (rx, ry, rz) of ``top_down_matrix(yaw)``, as UR poses take it."""
    x, y, _, _ = top_down_quaternion(yaw)
    return (math.pi * x, math.pi * y, 0.0)


# -- RealSense --------------------------------------------------------------------------------------

class RealSenseCamera:
    """An Intel RealSense RGB-D camera: colour rgb8 and depth z16 aligned to it, depth in metres."""

    name = "realsense"

    def __init__(self, context: DriverContext, serial: str | None = None, width: int = 640, height: int = 480,
                 fps: int = 30, timeout_ms: int = 5000, warmup: int = 10):
        self._rs = rs = require_extra("pyrealsense2", "realsense", "pyrealsense2", "realsense camera")
        self.context = context
        self.timeout_ms = int(timeout_ms)
        self.source = f"camera realsense {serial}" if serial else "camera realsense"
        config = rs.config()
        if serial:
            config.enable_device(str(serial))
        config.enable_stream(rs.stream.color, int(width), int(height), rs.format.rgb8, int(fps))
        config.enable_stream(rs.stream.depth, int(width), int(height), rs.format.z16, int(fps))
        self._pipeline = rs.pipeline()
        try:
            profile = self._pipeline.start(config)
        except RuntimeError as exc:
            raise CameraError(f"cannot start the camera at {width}x{height} {fps} fps: {exc}", source=self.source,
                              fix="plug the camera into a USB 3 port, check its serial with rs-enumerate-devices "
                              "and that it supports this resolution") from None
        self._running = True
        try:
            self._depth_scale = float(profile.get_device().first_depth_sensor().get_depth_scale())
            self._intrinsics = _realsense_intrinsics(profile.get_stream(rs.stream.color))
            self._align = rs.align(rs.stream.color)
            for _ in range(int(warmup)):           # let auto exposure settle
                self._wait()
        except BaseException:
            self.close()
            raise

    def intrinsics(self) -> Intrinsics:
        return self._intrinsics

    def capture(self) -> Frame:
        frames = self._align.process(self._wait())
        color, depth = frames.get_color_frame(), frames.get_depth_frame()
        if not color or not depth:
            raise CameraError("the frame set lacks a colour or a depth image", source=self.source,
                              fix="check the USB cable and that no other program uses the camera")
        rgb = np.asanyarray(color.get_data()).copy()
        metres = np.asanyarray(depth.get_data()).astype(np.float32) * np.float32(self._depth_scale)
        return Frame(rgb=rgb, depth=metres, timestamp=float(frames.get_timestamp()) / 1000.0)

    def close(self) -> None:
        if self._running:
            self._running = False
            try:
                self._pipeline.stop()
            except RuntimeError:
                pass

    def _wait(self):
        try:
            return self._pipeline.wait_for_frames(self.timeout_ms)
        except RuntimeError as exc:
            raise CameraError(f"no frame within {self.timeout_ms} ms ({exc})", source=self.source,
                              fix="check the USB cable (a USB 3 port) and that no other program uses the "
                              "camera") from None


def _realsense_intrinsics(stream_profile) -> Intrinsics:
    intr = stream_profile.as_video_stream_profile().get_intrinsics()
    return Intrinsics(int(intr.width), int(intr.height), float(intr.fx), float(intr.fy), float(intr.ppx),
                      float(intr.ppy))


# -- arms -------------------------------------------------------------------------------------------

def _waypoints(command: RobotCommand, source: str) -> tuple[Waypoint, ...]:
    if not command.waypoints:
        raise RobotError(f"{command.kind} #{command.index} has no waypoints", source=source,
                         fix="this is a bug in iosg: every command for a real arm spells its waypoints out")
    return command.waypoints


HAND_JAW_TURN = math.pi / 2     # yaw of the Franka Hand's x axis relative to its finger axis (y)


class FrankaRobot:
    """A Franka Emika (Panda / FR3) arm with the Franka Hand, through franky (pip package franky-control).

    ``speed`` is franky's relative dynamics factor (0-1) of "normal" moves; "slow" ones use half of it.
    ``held`` is the grasp's success and more than 2 mm between the fingers at the end of the command.
    """

    name = "franka"

    def __init__(self, context: DriverContext, host: str, speed: float = 0.1, grasp_force: float = 20.0,
                 gripper_width: float = 0.08, gripper_speed: float = 0.05):
        self._franky = franky = require_extra("franky", "franka", "franky-control", "franka robot")
        require_poses(context, "franka robot")
        self.context = context
        self.speed = float(speed)
        self.grasp_force = float(grasp_force)
        self.gripper_width = float(gripper_width)
        self.gripper_speed = float(gripper_speed)
        self.source = f"robot franka {host}"
        self._fingers: str | None = None        # open | closed | None (not known yet)
        try:
            self._robot = franky.Robot(str(host))
            self._robot.recover_from_errors()
            self._robot.relative_dynamics_factor = self.speed
            self._gripper = franky.Gripper(str(host))
        except Exception as exc:                  # franky raises its own (pybind) exception types
            raise RobotError(f"cannot connect to the arm: {exc}", source=self.source,
                             fix="unlock the joints and activate FCI in Desk, and check the host") from None

    def execute(self, command: RobotCommand) -> RobotReply:
        waypoints = _waypoints(command, self.source)
        grasped = None
        try:
            for waypoint in waypoints:
                self._set_fingers(waypoint.gripper)
                self._move(waypoint)
                if waypoint.gripper == "close":
                    grasped = bool(self._gripper.grasp(0.0, self.gripper_speed, self.grasp_force,
                                                       epsilon_outer=self.gripper_width))
                    self._fingers = "closed"
            width = float(self._gripper.width)
        except Exception as exc:
            raise RobotError(f"{command.kind} #{command.index} failed: {exc}", source=self.source,
                             fix="clear the arm's fault (Desk), check that the motion is reachable and "
                             "collision-free, then restart the run") from None
        held = bool(grasped) and self._fingers == "closed" and width > MIN_HELD_WIDTH
        return RobotReply(held, None, detail={"grasp_succeeded": grasped, "gripper_width": width})

    def stop(self) -> None:
        try:
            self._robot.stop()
        except Exception:
            pass

    def close(self) -> None:
        self._robot = self._gripper = None

    def _set_fingers(self, state: str) -> None:
        if state == "open" and self._fingers != "open":
            self._gripper.move(self.gripper_width, self.gripper_speed)
            self._fingers = "open"
        elif state == "closed" and self._fingers != "closed":
            self._gripper.move(0.0, self.gripper_speed)
            self._fingers = "closed"

    def _move(self, waypoint: Waypoint) -> None:
        franky = self._franky
        self._robot.relative_dynamics_factor = self.speed * (SLOW if waypoint.speed == "slow" else 1.0)
        # the Franka Hand's fingers slide along the flange's y axis: turn it a quarter so they close along yaw
        pose = franky.Affine(np.asarray(waypoint.position, dtype=float),
                             np.asarray(top_down_quaternion(fold_yaw(waypoint.yaw + HAND_JAW_TURN)), dtype=float))
        self._robot.move(franky.CartesianMotion(pose))


class URRobot:
    """A Universal Robots arm through ur-rtde, the gripper driven by a tool digital output.

    ``speed`` (m/s) and ``acceleration`` (m/s^2) are those of ``moveL``; "slow" moves use half the speed.
    The output ``gripper_output`` set True closes the gripper, False opens it; ``gripper_wait`` seconds
    are given to it. With ``held_input``, the digital input (ur-rtde numbering: 0-7 standard, 8-15
    configurable, 16-17 tool) that is True while something is held; without it the driver cannot tell,
    and replies held False with ``detail["held_unknown"] = True``.
    """

    name = "ur"

    def __init__(self, context: DriverContext, host: str, speed: float = 0.1, acceleration: float = 0.3,
                 gripper_output: int = 0, held_input: int | None = None, gripper_wait: float = 0.5):
        modules = [require_extra(name, "ur", "ur-rtde", "ur robot")
                   for name in ("rtde_control", "rtde_receive", "rtde_io")]
        rtde_control, rtde_receive, rtde_io = modules
        require_poses(context, "ur robot")
        self.context = context
        self.speed = float(speed)
        self.acceleration = float(acceleration)
        self.gripper_output = int(gripper_output)
        self.held_input = None if held_input is None else int(held_input)
        self.gripper_wait = float(gripper_wait)
        self.source = f"robot ur {host}"
        self._fingers: str | None = None
        try:
            self._control = rtde_control.RTDEControlInterface(str(host))
            self._receive = rtde_receive.RTDEReceiveInterface(str(host))
            self._io = rtde_io.RTDEIOInterface(str(host))
        except Exception as exc:                  # ur-rtde raises RuntimeError when it cannot connect
            self.close()
            raise RobotError(f"cannot connect to the arm: {exc}", source=self.source,
                             fix="power the arm on, put it in remote control mode, and check the host") from None

    def execute(self, command: RobotCommand) -> RobotReply:
        waypoints = _waypoints(command, self.source)
        grasped = False
        try:
            for waypoint in waypoints:
                self._set_fingers(waypoint.gripper)
                self._move(waypoint, command)
                if waypoint.gripper == "close":
                    self._set_gripper(True)
                    grasped = True
            held = self._held() if grasped and self._fingers == "closed" else False
        except RobotError:
            raise
        except Exception as exc:
            raise RobotError(f"{command.kind} #{command.index} failed: {exc}", source=self.source,
                             fix="check the arm's state on the pendant, then restart the run") from None
        if grasped and held is None:
            return RobotReply(False, None, detail={"held_unknown": True})
        return RobotReply(bool(held), None, detail={})

    def stop(self) -> None:
        try:
            self._control.stopL()
        except Exception:
            pass

    def close(self) -> None:
        for part in ("_control", "_receive", "_io"):
            interface = getattr(self, part, None)
            for method in ("stopScript", "disconnect") if part == "_control" else ("disconnect",):
                try:
                    getattr(interface, method)()
                except Exception:
                    pass
            setattr(self, part, None)

    def _set_fingers(self, state: str) -> None:
        if state in ("open", "closed") and self._fingers != state:
            self._set_gripper(state == "closed")

    def _set_gripper(self, closed: bool) -> None:
        self._io.setToolDigitalOut(self.gripper_output, closed)
        time.sleep(self.gripper_wait)
        self._fingers = "closed" if closed else "open"

    def _held(self) -> bool | None:
        if self.held_input is None:
            return None
        return bool(self._receive.getDigitalInState(self.held_input))

    def _move(self, waypoint: Waypoint, command: RobotCommand) -> None:
        pose = [float(v) for v in waypoint.position] + list(top_down_rotvec(fold_yaw(waypoint.yaw)))
        speed = self.speed * (SLOW if waypoint.speed == "slow" else 1.0)
        if not self._control.moveL(pose, speed, self.acceleration):
            raise RobotError(f"{command.kind} #{command.index}: moveL to {[round(v, 4) for v in pose]} failed",
                             source=self.source, fix="check the pendant for a protective stop or an unreachable "
                             "pose, then restart the run")
