"""The calibration file of a real set-up: camera intrinsics, camera-to-robot transform, workspace, table, tool.

Everything is in the robot's base frame (metres, radians), which plays the simulator's world frame: the
workspace box, the table height (heightmaps measure heights above it) and the safety limits. See README,
"Running on a real arm", for the YAML form; ``load_calibration`` validates it and names file, field and fix.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from iosg_cli.errors import IosgError
from iosg_cli.real.drivers import Intrinsics
from iosg_cli.scene.loader import YamlSection
from iosg_cli.scene.quote import quote
from iosg_cli.sim.primitives import PrimitiveConfig
from iosg_cli.types import CameraInfo, Workspace


class CalibrationError(IosgError):
    """A calibration file that cannot be used."""


# an example for each list field, shown in its fix (a list of zeros would be a wrong answer for most of them)
VECTOR_EXAMPLES = {"camera.depth_range": "[0.05, 2.0] (metres)", "camera_to_robot.translation": "[0.5, 0.0, 0.75] "
                   "(metres)", "camera_to_robot.quaternion": "[0.0, 1.0, 0.0, 0.0] (x, y, z, w)",
                   "workspace.x": "[0.276, 0.724] (metres)", "workspace.y": "[-0.224, 0.224] (metres)",
                   "limits.x": "[0.176, 0.824] (metres)", "limits.y": "[-0.324, 0.36] (metres)",
                   "limits.z": "[0.005, 0.35] (metres)", "tool.offset": "[0.0, 0.0, 0.0] (metres)",
                   "poses.home": "[0.30, 0.35, 0.30] (metres)", "poses.drop": "[0.50, 0.30, 0.10] (metres)"}


class _Section(YamlSection):
    error_type = CalibrationError

    def vector(self, key: str, n: int, default=None):
        """A list of ``n`` finite numbers; an entry that is not one (.nan, .inf, text) is named with its place."""
        if not self.has(key):
            return default
        value, field = self.data[key], self.sub(key)
        example = VECTOR_EXAMPLES.get(field, f"[{', '.join(['0.0'] * n)}]")
        if not isinstance(value, (list, tuple)) or len(value) != n:
            raise self.error(f"must be a list of {n} numbers, got {quote(value)}", f"write e.g. {example}",
                             field=field)
        for k, v in enumerate(value):
            if not _finite_number(v):
                raise self.error(f"entry {k + 1} of {n} is {quote(v)}, {_not_a_finite_number(v)}",
                                 f"write {n} numbers, e.g. {example}, with no .nan or .inf", field=field)
        return tuple(float(v) for v in value)


@dataclass(frozen=True)
class ToolConfig:
    """Where the commanded point sits relative to the fingertips' centre, and the jaw axis's yaw offset."""

    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)   # added to every commanded position (robot frame)
    yaw_offset: float = 0.0                               # added to every commanded yaw


@dataclass(frozen=True)
class Poses:
    """Fingertip positions (robot frame) outside the motions: ``home``, out of the camera's view, ends every
    command; ``drop``, beside the workspace, is where an object that is not the target is put down."""

    home: tuple[float, float, float] | None = None
    drop: tuple[float, float, float] | None = None


@dataclass(frozen=True)
class Limits:
    """The box the fingertips must stay in (robot frame, tool offset not included); None: derived from the
    workspace."""

    x: tuple[float, float] | None = None
    y: tuple[float, float] | None = None
    z: tuple[float, float] | None = None


@dataclass(frozen=True)
class DepthLimits:
    """How much missing depth a frame may have: small holes are filled, large ones refuse the frame."""

    max_hole_area: float = 0.01        # largest hole filled, as a fraction of the image
    max_invalid: float = 0.30          # most missing depth in total, as a fraction of the image
    max_workspace_invalid: float = 0.05   # most missing depth among the pixels that look at the workspace


# the primitives' sizes a calibration file may change (the rest of PrimitiveConfig is the simulator's)
MOTION_FIELDS = ("push_length", "push_clearance", "min_push_height", "grasp_depth", "min_grasp_height",
                 "approach_height", "clearance", "lift")


@dataclass(frozen=True)
class Calibration:
    """A validated calibration. ``intrinsics`` None means: read them from the camera (``from-device``)."""

    camera_to_robot: np.ndarray = field(default_factory=lambda: np.eye(4))
    intrinsics: Intrinsics | None = None
    workspace: Workspace = field(default_factory=Workspace)
    tool: ToolConfig = field(default_factory=ToolConfig)
    limits: Limits = field(default_factory=Limits)
    poses: Poses = field(default_factory=Poses)
    depth: DepthLimits = field(default_factory=DepthLimits)
    motion: PrimitiveConfig = field(default_factory=PrimitiveConfig)
    depth_range: tuple[float, float] = (0.05, 2.0)
    source: str = "<calibration>"

    @property
    def table_height(self) -> float:
        return float(self.workspace.z[0])

    def safety_box(self) -> tuple[tuple[float, float], tuple[float, float], tuple[float, float]]:
        """(x, y, z) ranges every commanded position must lie in: the given limits, or the workspace grown by
        one push length sideways and from just above the table to the approach height (plus 5 cm) upwards."""
        ws, m = self.workspace, self.motion
        x = self.limits.x or (ws.x[0] - m.push_length, ws.x[1] + m.push_length)
        y = self.limits.y or (ws.y[0] - m.push_length, ws.y[1] + m.push_length)
        z = self.limits.z or (self.table_height + 0.005, self.table_height + m.approach_height + 0.05)
        return tuple(x), tuple(y), tuple(z)

    def camera_info(self, intrinsics: Intrinsics) -> CameraInfo:
        near, far = self.depth_range
        return CameraInfo(intrinsics.width, intrinsics.height, intrinsics.fx, intrinsics.fy, intrinsics.cx,
                          intrinsics.cy, np.asarray(self.camera_to_robot, dtype=np.float64), near, far)

    def with_table_height(self, height: float) -> "Calibration":
        ws = self.workspace
        span = ws.z[1] - ws.z[0]
        return replace(self, workspace=Workspace(ws.x, ws.y, (height, height + span), ws.resolution))

    def to_dict(self) -> dict:
        ws = self.workspace
        out: dict[str, Any] = {
            "camera": {"intrinsics": self.intrinsics.to_dict() if self.intrinsics else "from-device",
                       "depth_range": [float(v) for v in self.depth_range]},
            "camera_to_robot": {"matrix": [[float(v) for v in row] for row in np.asarray(self.camera_to_robot)]},
            "workspace": {"x": [float(v) for v in ws.x], "y": [float(v) for v in ws.y],
                          "height": float(ws.z[1] - ws.z[0]), "resolution": float(ws.resolution)},
            "table_height": float(ws.z[0]),
            "tool": {"offset": [float(v) for v in self.tool.offset], "yaw_offset": float(self.tool.yaw_offset)},
            "depth": {"max_hole_area": self.depth.max_hole_area, "max_invalid": self.depth.max_invalid,
                      "max_workspace_invalid": self.depth.max_workspace_invalid},
            "motion": {k: float(getattr(self.motion, k)) for k in MOTION_FIELDS},
        }
        limits = {k: [float(v) for v in getattr(self.limits, k)] for k in ("x", "y", "z") if getattr(self.limits, k)}
        if limits:
            out["limits"] = limits
        poses = {k: [float(v) for v in getattr(self.poses, k)] for k in ("home", "drop") if getattr(self.poses, k)}
        if poses:
            out["poses"] = poses
        return out


def dump_calibration(cal: Calibration) -> str:
    return yaml.safe_dump(cal.to_dict(), sort_keys=False, default_flow_style=None)


def sim_calibration(camera=None, workspace: Workspace | None = None) -> Calibration:
    """The calibration of the simulator's camera (robot frame = simulator world): for rehearsal and tests."""
    from iosg_cli.sim.camera import CameraSpec

    spec = camera or CameraSpec()
    info = spec.info()
    return Calibration(camera_to_robot=np.asarray(info.pose, dtype=np.float64), intrinsics=None,
                       workspace=workspace or Workspace(), depth_range=(spec.near, spec.far), source="<sim>")


# ---------------------------------------------------------------- loading

def load_calibration(path: str | Path) -> Calibration:
    """Read and validate a calibration YAML file."""
    path = Path(path)
    source = str(path)
    if path.is_dir():
        raise CalibrationError("is a folder, not a calibration file", source=source,
                               fix="give the calibration YAML file itself (a run-real record keeps its own as "
                                   "calibration.yaml)")
    if not path.is_file():
        raise CalibrationError("calibration file not found", source=source,
                               fix="check the path; 'iosg calibrate sim --out FILE' writes an example to start from")
    from iosg_cli.scene.safe_yaml import load_yaml_file

    data = load_yaml_file(path, "calibration", error=CalibrationError)    # bounded: size, nesting, aliases, UTF-8
    return calibration_from_dict(data, source)


def calibration_from_dict(data: Any, source: str = "<calibration>") -> Calibration:
    top = _Section(data if data is not None else {}, "", source,
                   ("version", "camera", "camera_to_robot", "workspace", "table_height", "tool", "limits",
                    "poses", "depth", "motion"))
    if not top.has("camera_to_robot"):
        raise top.error("missing field 'camera_to_robot'", "give the camera pose in the robot frame: "
                        "matrix: [[...] x 4] or translation: [x, y, z] with quaternion: [x, y, z, w]",
                        field="camera_to_robot")
    intrinsics, depth_range = _camera(top, source)
    pose = _pose(_Section(top.data["camera_to_robot"], "camera_to_robot", source,
                          ("matrix", "translation", "quaternion", "rotation")))
    table = top.number("table_height", 0.0, lo=-5.0, hi=5.0)
    workspace = _workspace(top, source, table)
    tool = _tool(top, source)
    limits = _limits(top, source)
    poses = _poses(top, source)
    depth = _depth_limits(top, source)
    motion = _motion(top, source)
    cal = Calibration(pose, intrinsics, workspace, tool, limits, poses, depth, motion, depth_range, source)
    _check_limits(cal, top)
    return cal


def _camera(top: _Section, source: str) -> tuple[Intrinsics | None, tuple[float, float]]:
    if not top.has("camera"):
        return None, (0.05, 2.0)
    cam = _Section(top.data["camera"], "camera", source, ("intrinsics", "depth_range"))
    depth_range = cam.vector("depth_range", 2, (0.05, 2.0))
    if not 0 < depth_range[0] < depth_range[1]:
        raise cam.error(f"depth_range {list(depth_range)} must be 0 < near < far", "write e.g. [0.1, 2.0] (metres)",
                        field="camera.depth_range")
    raw = cam.get("intrinsics", "from-device")
    if raw == "from-device":
        return None, depth_range
    if isinstance(raw, str):
        raise cam.error(f"unknown value {raw!r}", "write 'from-device' or a mapping width, height, fx, fy, cx, cy",
                        field="camera.intrinsics")
    sec = _Section(raw, "camera.intrinsics", source, ("width", "height", "fx", "fy", "cx", "cy"))
    values = {}
    for key in ("width", "height", "fx", "fy", "cx", "cy"):
        if not sec.has(key):
            raise sec.error(f"missing field '{key}'", "give width, height (pixels), fx, fy, cx, cy (pixels)",
                            field=sec.sub(key))
        integer = key in ("width", "height")
        values[key] = sec.number(key, lo=1 if integer else 1e-6, hi=100000, integer=integer)
    for key, size in (("cx", "width"), ("cy", "height")):
        if not 0 <= values[key] <= values[size]:
            raise sec.error(f"{key} = {values[key]} lies outside the image (0..{values[size]})",
                            "give the principal point in pixels", field=sec.sub(key))
    return Intrinsics(**values), depth_range


def _pose(sec: _Section) -> np.ndarray:
    if sec.has("matrix"):
        m = sec.get("matrix")
        if not (isinstance(m, list) and len(m) in (3, 4) and all(isinstance(r, list) and len(r) == 4 for r in m)):
            raise sec.error("must be 3 or 4 rows of 4 numbers", "write the 4x4 camera-to-robot matrix row by row",
                            field=sec.sub("matrix"))
        _matrix_numbers(sec, m)
        pose = np.eye(4)
        pose[:len(m)] = np.asarray(m, dtype=np.float64)
        if len(m) == 4 and not np.allclose(pose[3], [0, 0, 0, 1], atol=1e-6):
            raise sec.error(f"the last row must be [0, 0, 0, 1], got {m[3]}", "write a rigid transform",
                            field=sec.sub("matrix"))
        rot = pose[:3, :3]
        field_name = sec.sub("matrix")
    else:
        if not sec.has("translation"):
            raise sec.error("give 'matrix', or 'translation' with 'quaternion' (x, y, z, w)",
                            "write the camera pose in the robot frame", field=sec.path)
        t = sec.vector("translation", 3)
        q = sec.vector("quaternion", 4)
        if q is None:
            raise sec.error("missing field 'quaternion'", "write quaternion: [x, y, z, w]", field=sec.sub("quaternion"))
        norm = math.sqrt(sum(v * v for v in q))
        if not 0.9 < norm < 1.1:
            raise sec.error(f"quaternion {list(q)} has norm {norm:.3f}", "write a unit quaternion [x, y, z, w]",
                            field=sec.sub("quaternion"))
        rot = quaternion_matrix(np.asarray(q) / norm)
        pose = np.eye(4)
        pose[:3, :3], pose[:3, 3] = rot, t
        field_name = sec.sub("quaternion")
    if not (np.allclose(rot.T @ rot, np.eye(3), atol=1e-3) and np.linalg.det(rot) > 0):
        raise sec.error("the rotation part is not a rotation (orthonormal, determinant +1)",
                        "write the rotation with at least 4 decimals; check row/column order", field=field_name)
    return pose


def _matrix_numbers(sec: _Section, rows: list) -> None:
    """Refuse a matrix entry that is not a number, or not a finite one (.nan, .inf), naming its row and column."""
    for r, row in enumerate(rows):
        for c, value in enumerate(row):
            if _finite_number(value):
                continue
            raise sec.error(f"row {r + 1}, column {c + 1} is {quote(value)}, {_not_a_finite_number(value)}",
                            "write the 4x4 camera-to-robot matrix in numbers, metres for the translation (no .nan "
                            "or .inf)", field=sec.sub("matrix"))


def _finite_number(value) -> bool:
    """A real number (not a bool) that a float holds and is finite (a 400-digit integer is not)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    try:
        return math.isfinite(float(value))
    except OverflowError:
        return False


def _not_a_finite_number(value) -> str:
    """What a value that is not a finite number is, in words."""
    number = isinstance(value, (int, float)) and not isinstance(value, bool)
    return f"not a {'finite ' if number else ''}number"


def quaternion_matrix(q) -> np.ndarray:
    """Rotation matrix of a unit quaternion (x, y, z, w)."""
    x, y, z, w = (float(v) for v in q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _range(sec: _Section, key: str, default=None):
    value = sec.vector(key, 2, default)
    if value is not None and not value[0] < value[1]:
        raise sec.error(f"{list(value)} must be [low, high] with low < high", "write [low, high] in metres",
                        field=sec.sub(key))
    return value


def _workspace(top: _Section, source: str, table: float) -> Workspace:
    default = Workspace()
    if not top.has("workspace"):
        return Workspace(default.x, default.y, (table, table + default.z[1] - default.z[0]), default.resolution)
    sec = _Section(top.data["workspace"], "workspace", source, ("x", "y", "height", "resolution"))
    x, y = _range(sec, "x", default.x), _range(sec, "y", default.y)
    height = sec.number("height", default.z[1] - default.z[0], lo=0.05, hi=2.0)
    res = sec.number("resolution", default.resolution, lo=0.0005, hi=0.02)
    ws = Workspace(x, y, (table, table + height), res)
    for key, span in (("x", x[1] - x[0]), ("y", y[1] - y[0])):
        cells = span / res
        if not math.isfinite(cells) or cells > 1e6:
            raise sec.error(f"the {key} span {span:.4g} m is far too large", "give the workspace in metres, e.g. "
                            "x: [0.276, 0.724]", field=sec.sub(key))
        if abs(cells - round(cells)) > 1e-6 * max(1.0, cells):
            raise sec.error(f"the {key} span {span:.4f} m is not a whole number of {res} m cells",
                            "make x and y spans multiples of the resolution (the default: 0.448 m at 0.002 m)",
                            field=sec.sub(key))
    rows, cols = ws.shape
    if rows < 32 or cols < 32 or rows * cols > 4096 * 4096:
        raise sec.error(f"the heightmap would be {rows} x {cols} cells", "choose a workspace of 32 to 4096 cells "
                        "on each side (the shipped models use 224 x 224)", field=sec.path)
    return ws


def _tool(top: _Section, source: str) -> ToolConfig:
    if not top.has("tool"):
        return ToolConfig()
    sec = _Section(top.data["tool"], "tool", source, ("offset", "yaw_offset"))
    return ToolConfig(sec.vector("offset", 3, (0.0, 0.0, 0.0)), sec.number("yaw_offset", 0.0, lo=-7.0, hi=7.0))


def _limits(top: _Section, source: str) -> Limits:
    if not top.has("limits"):
        return Limits()
    sec = _Section(top.data["limits"], "limits", source, ("x", "y", "z"))
    return Limits(_range(sec, "x"), _range(sec, "y"), _range(sec, "z"))


def _poses(top: _Section, source: str) -> Poses:
    if not top.has("poses"):
        return Poses()
    sec = _Section(top.data["poses"], "poses", source, ("home", "drop"))
    return Poses(sec.vector("home", 3), sec.vector("drop", 3))


def _depth_limits(top: _Section, source: str) -> DepthLimits:
    if not top.has("depth"):
        return DepthLimits()
    sec = _Section(top.data["depth"], "depth", source, ("max_hole_area", "max_invalid", "max_workspace_invalid"))
    d = DepthLimits()
    return DepthLimits(sec.number("max_hole_area", d.max_hole_area, lo=0.0, hi=1.0),
                       sec.number("max_invalid", d.max_invalid, lo=0.0, hi=1.0),
                       sec.number("max_workspace_invalid", d.max_workspace_invalid, lo=0.0, hi=1.0))


def _motion(top: _Section, source: str) -> PrimitiveConfig:
    if not top.has("motion"):
        return PrimitiveConfig()
    sec = _Section(top.data["motion"], "motion", source, MOTION_FIELDS)
    d = PrimitiveConfig()
    return replace(d, **{k: sec.number(k, getattr(d, k), lo=0.0, hi=1.0) for k in MOTION_FIELDS})


def _check_limits(cal: Calibration, top: _Section) -> None:
    """The workspace and the poses must fit inside the safety box, or they could never be reached."""
    (x0, x1), (y0, y1), (z0, z1) = cal.safety_box()
    ws = cal.workspace
    if not (x0 <= ws.x[0] and ws.x[1] <= x1 and y0 <= ws.y[0] and ws.y[1] <= y1):
        raise top.error(f"the workspace x {list(ws.x)}, y {list(ws.y)} is not inside the limits x [{x0}, {x1}], "
                        f"y [{y0}, {y1}]", "widen limits.x / limits.y or shrink the workspace", field="limits")
    approach = cal.table_height + cal.motion.approach_height
    if not z0 < approach <= z1 + 1e-9:
        field_name = "limits.z" if cal.limits.z else "motion.approach_height"
        raise top.error(f"the approach height {approach:.3f} m is outside the fingertips' height limits "
                        f"[{z0:.3f}, {z1:.3f}]", "raise limits.z's high end or lower motion.approach_height",
                        field=field_name)
    lowest = cal.table_height + min(cal.motion.min_push_height, cal.motion.min_grasp_height)
    if lowest < z0 - 1e-9:
        raise top.error(f"pushes or grasps may go down to {lowest:.4f} m, below the height limit {z0:.4f} m",
                        "raise motion.min_push_height / min_grasp_height, or lower limits.z", field="motion")
    for name in ("home", "drop"):
        p = getattr(cal.poses, name)
        if p is not None and not (x0 <= p[0] <= x1 and y0 <= p[1] <= y1 and z0 <= p[2] <= z1):
            raise top.error(f"poses.{name} {list(p)} is outside the limits x [{x0:.3f}, {x1:.3f}], "
                            f"y [{y0:.3f}, {y1:.3f}], z [{z0:.3f}, {z1:.3f}]",
                            "widen limits to include it (only where the arm can safely go)", field=f"poses.{name}")
