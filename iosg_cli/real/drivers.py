"""What camera and robot drivers exchange with iosg: frames, robot commands, replies, and the two protocols.

A camera gives RGB-D frames; a robot executes one primitive at a time, given in the robot frame, and
says whether something is held. Drivers are found through the entry-point groups ``iosg.cameras`` and
``iosg.robots`` (``iosg_cli.real.registry``); each factory takes a ``DriverContext`` and keyword options.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from iosg_cli.errors import IosgError


class DriverError(IosgError):
    """A camera or robot failed: it stopped answering, refused or sent nonsense. The run stops safely."""


class CameraError(DriverError):
    """The camera gave no usable frame."""


class RobotError(DriverError):
    """The robot (or its controller) failed to execute or to answer."""


class UnsafeAction(IosgError):
    """An action outside the workspace or height limits: it is never sent to the robot."""


class OperatorStop(Exception):
    """The operator declined a motion (``--confirm``) or asked to stop."""


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics of the colour image the depth is aligned to (OpenCV convention)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def to_dict(self) -> dict:
        return {"width": int(self.width), "height": int(self.height), "fx": float(self.fx), "fy": float(self.fy),
                "cx": float(self.cx), "cy": float(self.cy)}


@dataclass
class Frame:
    """One RGB-D capture: colour (h, w, 3) uint8 and z-depth (h, w) float32 metres, aligned to the colour."""

    rgb: np.ndarray
    depth: np.ndarray
    timestamp: float = 0.0


@dataclass(frozen=True)
class Waypoint:
    """One straight-line move of the tool centre point, robot frame; ``gripper`` is its state during the move."""

    position: tuple[float, float, float]
    yaw: float
    gripper: str            # open | closed | close (close the fingers at this point, after the move)
    speed: str = "normal"   # normal | slow (contact moves: descending onto clutter, pushing)

    def to_dict(self) -> dict:
        return {"position": [float(v) for v in self.position], "yaw": float(self.yaw), "gripper": self.gripper,
                "speed": self.speed}


@dataclass(frozen=True)
class RobotCommand:
    """A primitive in the robot frame (metres, radians), ready for a driver.

    ``position`` is where the tool centre point acts: the push's start (closed fingertips just above the
    surface) or the grasp's closing point. ``yaw`` is the hand's yaw: the direction the jaws close along
    (tool yaw offset included). ``direction`` is the push direction (cos theta, sin theta) and ``length``
    its length; a grasp has length 0 and ``depth``, how far below the local surface it closes.
    ``free_height`` is the height at which the hand moves freely above the clutter; ``waypoints`` spell
    the whole motion out for drivers that execute straight-line moves, ending at the calibration's home
    pose when it has one. A ``place`` follows a grasp that held an object other than the target: to the
    calibration's drop pose, open, home (no waypoints without a drop pose: the driver puts it away).
    """

    kind: str                                   # push | grasp | place (put a non-target object down)
    position: tuple[float, float, float]
    yaw: float
    direction: tuple[float, float]
    length: float
    depth: float
    free_height: float
    waypoints: tuple[Waypoint, ...] = ()
    index: int = 0                              # motion number in the run (0 for the first)

    @property
    def end(self) -> tuple[float, float, float]:
        x, y, z = self.position
        return (x + self.direction[0] * self.length, y + self.direction[1] * self.length, z)

    def to_dict(self) -> dict:
        """Plain data (JSON); a value that is not known (a ``place`` without a drop pose) is None."""
        return {"kind": self.kind, "index": int(self.index), "position": _numbers(self.position),
                "yaw": _number(self.yaw), "direction": _numbers(self.direction),
                "length": _number(self.length), "depth": _number(self.depth),
                "free_height": _number(self.free_height), "end": _numbers(self.end),
                "waypoints": [w.to_dict() for w in self.waypoints]}


def _number(value) -> float | None:
    value = float(value)
    return value if math.isfinite(value) else None


def _numbers(values) -> list | None:
    out = [_number(v) for v in values]
    return None if any(v is None for v in out) else out


@dataclass
class RobotReply:
    """What a robot says after a primitive: whether the hand holds an object, and whether it is the target.

    ``held_target`` None means the robot cannot tell; iosg then decides from the similarity map
    at the grasp (see ``RealEnvConfig.target_threshold``).
    """

    held: bool = False
    held_target: bool | None = None
    detail: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"held": bool(self.held), "held_target": self.held_target, "detail": dict(self.detail)}


@runtime_checkable
class Camera(Protocol):
    """An RGB-D camera. ``intrinsics()`` gives the device's own (None when it has none to give)."""

    name: str

    def intrinsics(self) -> Intrinsics | None: ...

    def capture(self) -> Frame: ...

    def close(self) -> None: ...


@runtime_checkable
class Robot(Protocol):
    """An arm with a parallel-jaw gripper that executes top-down grasps and straight pushes."""

    name: str

    def execute(self, command: RobotCommand) -> RobotReply: ...

    def stop(self) -> None:
        """Stop safely (halt the motion, keep what is held); called after any fault, interruption or the end."""

    def close(self) -> None: ...


@dataclass
class DriverContext:
    """What a driver factory is given besides its options: the calibration, and things shared between the
    drivers of one run (the ``sim`` camera and robot share one simulator through ``shared``)."""

    calibration: Any = None
    shared: dict = field(default_factory=dict)
    say: Any = print                     # how a driver talks to the operator (the console in the CLI)
    ask: Any = None                      # ask(question) -> answer text; None: no operator (answers scripted)


def parse_options(items: list[str] | None, option: str) -> dict[str, Any]:
    """``key=value`` strings -> a dict; values read as YAML scalars (numbers, true/false, text), except that
    a value with a leading zero (a serial number, 0123) stays text."""
    import yaml

    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise IosgError(f"{item!r} is not key=value", source=option, fix=f"write {option} key=value, e.g. "
                            f"{option} host=192.168.1.10")
        text = value.strip()
        if len(text) > 1 and text[0] == "0" and text[1].isdigit():
            out[key] = text
            continue
        try:
            parsed = yaml.safe_load(value) if text else ""
        except yaml.YAMLError:
            parsed = value
        out[key] = parsed if isinstance(parsed, (int, float, bool, str)) or parsed is None else value
    return out


def non_finite(value, path: str = "") -> str | None:
    """Where in ``value`` (dicts, lists, numbers) the first non-finite number lies, as ``path.key[i]``; None when
    every number is finite."""
    if isinstance(value, (float, np.floating)):
        return None if math.isfinite(value) else path
    if isinstance(value, np.ndarray):
        return non_finite(value.tolist(), path)
    if isinstance(value, dict):
        items = ((f"{path}.{k}" if path else str(k), v) for k, v in value.items())
    elif isinstance(value, (list, tuple)):
        items = ((f"{path}[{i}]", v) for i, v in enumerate(value))
    else:
        return None
    return next((where for where in (non_finite(v, p) for p, v in items) if where is not None), None)


def check_finite(values, what: str) -> None:
    if not all(math.isfinite(float(v)) for v in values):
        raise UnsafeAction(f"{what} is not finite: {list(values)}", fix="this is a bug in the policy or the "
                           "calibration; the action was not sent")
