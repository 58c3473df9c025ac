"""Whether the camera sees the workspace a calibration names: enough depth points above it, inside its heights,
and every corner inside the image. ``run-real`` and ``calibrate`` refuse a calibration that fails, before any
motion."""

from __future__ import annotations

import numpy as np

from iosg_cli.geometry import depth_to_points, world_to_image
from iosg_cli.real.calibration import Calibration, CalibrationError
from iosg_cli.types import CameraInfo

MIN_WORKSPACE_POINTS = 100      # depth points a frame must have inside the workspace for the camera to see it
MAX_CAMERA_DISTANCE = 10.0      # metres from the robot base; a camera farther away is a translation in millimetres
MAX_BELOW_TABLE = 0.05          # metres below table_height a point may lie and still count (noise, a slope)
CORNER_MARGIN_PX = 2.0          # pixels a workspace corner may project beyond the image's edge (rounding)


def workspace_corners(cal: Calibration) -> dict[str, np.ndarray]:
    """The four corners of the workspace on the table, robot frame."""
    ws, z = cal.workspace, cal.table_height
    return {"x_min,y_min": np.array([ws.x[0], ws.y[0], z]), "x_max,y_min": np.array([ws.x[1], ws.y[0], z]),
            "x_max,y_max": np.array([ws.x[1], ws.y[1], z]), "x_min,y_max": np.array([ws.x[0], ws.y[1], z])}


def workspace_points(depth: np.ndarray, camera: CameraInfo, cal: Calibration) -> np.ndarray:
    """The frame's depth points (robot frame, (n, 3)) that lie above the workspace's x-y rectangle."""
    depth = np.asarray(depth)
    pts = depth_to_points(depth, camera).astype(np.float64)
    ws = cal.workspace
    keep = (depth.reshape(-1) > 0) & np.isfinite(pts).all(axis=1) & (pts[:, 0] >= ws.x[0]) & \
        (pts[:, 0] <= ws.x[1]) & (pts[:, 1] >= ws.y[0]) & (pts[:, 1] <= ws.y[1])
    return pts[keep]


def workspace_in_view(depth: np.ndarray, camera: CameraInfo, cal: Calibration) -> np.ndarray:
    """``workspace_points``, refused (``CalibrationError``) when fewer than ``MIN_WORKSPACE_POINTS``: the camera does
    not see the workspace the calibration gives (a workspace elsewhere, a translation in millimetres)."""
    pts = workspace_points(depth, camera, cal)
    if len(pts) < MIN_WORKSPACE_POINTS:
        raise _not_in_view(len(pts), cal)
    return pts


def workspace_in_box(depth: np.ndarray, camera: CameraInfo, cal: Calibration) -> np.ndarray:
    """``workspace_in_view``, then those points within the workspace's heights (``MAX_BELOW_TABLE`` below
    table_height up to its top), refused (``CalibrationError``) when fewer than ``MIN_WORKSPACE_POINTS``: the
    heightmaps would be empty or flat (a table height, or a camera height, that is far off)."""
    pts = workspace_in_view(depth, camera, cal)
    ws = cal.workspace
    inside = (pts[:, 2] >= ws.z[0] - MAX_BELOW_TABLE) & (pts[:, 2] <= ws.z[1])
    count = int(inside.sum())
    if count < MIN_WORKSPACE_POINTS:
        around = round(float(np.median(pts[:, 2])), 3) + 0.0
        raise CalibrationError(
            f"only {count} of the {len(pts)} depth points above the workspace lie within its heights (z from "
            f"{ws.z[0] - MAX_BELOW_TABLE:g} to {ws.z[1]:g} m: from table_height {ws.z[0]:g} m up to the workspace "
            f"height {ws.z[1] - ws.z[0]:g} m above it); they lie around z {around:g} m, so the heightmaps would be "
            "empty",
            source=cal.source, field="table_height",
            fix="run 'iosg calibrate table' to fit table_height, and check the camera_to_robot translation (metres; "
                "its z is the camera's height above the robot base)")
    return pts[inside]


def workspace_in_image(camera: CameraInfo, cal: Calibration) -> dict[str, np.ndarray]:
    """The workspace's corners on the table projected into the image (name -> (u, v)), refused
    (``CalibrationError``) when one lies behind the camera or more than ``CORNER_MARGIN_PX`` beyond the image's
    edge: the camera would never see the cells there, which would read as table height."""
    names, points = zip(*workspace_corners(cal).items())
    uv, depth = world_to_image(np.array(points), camera)
    for name, point, pixel, z in zip(names, points, uv, depth):
        beyond = _beyond_image(pixel, z, camera)
        if beyond:
            raise _corner_outside(name, point, pixel, beyond, camera, cal)
    return dict(zip(names, uv))


def _beyond_image(pixel: np.ndarray, z: float, camera: CameraInfo) -> str:
    """How far ``pixel`` lies beyond the image (pixel centres at 0 .. width - 1), in words; '' when inside."""
    if not (z > 0 and np.isfinite(pixel).all()):
        return "behind the camera"
    (u, v), w, h, m = pixel, camera.width - 0.5, camera.height - 0.5, CORNER_MARGIN_PX
    sides = [(-0.5 - u, "left of the left edge"), (u - w, "right of the right edge"),
             (-0.5 - v, "above the top edge"), (v - h, "below the bottom edge")]
    return " and ".join(f"{d:.1f} px {side}" for d, side in sides if d > m)


def _corner_outside(name: str, point: np.ndarray, pixel: np.ndarray, beyond: str, camera: CameraInfo,
                    cal: Calibration) -> CalibrationError:
    x, y, z = (round(float(c), 4) + 0.0 for c in point)
    where = f"the workspace corner {name} (x {x:g}, y {y:g} m, on the table at z {z:g} m)"
    if beyond == "behind the camera":
        seen = f"{where} lies behind the camera"
    else:
        seen = f"{where} projects to pixel (u {pixel[0]:.1f}, v {pixel[1]:.1f}), {beyond} of the " \
               f"{camera.width} x {camera.height} image"
        edge = _table_point(np.clip(pixel, -0.5, [camera.width - 0.5, camera.height - 0.5]), camera, z)
        if edge is not None:
            seen += f"; the image's edge meets the table near x {edge[0]:.3f}, y {edge[1]:.3f} m"
    return CalibrationError(
        f"{seen}: the camera does not see that part of the workspace, whose cells would read as table height",
        source=cal.source, field="workspace",
        fix="shrink workspace x and y (metres, robot frame) to what the camera sees, or move the camera (and check "
            "camera_to_robot: metres, not millimetres) so that it sees the whole workspace; then run 'iosg calibrate "
            "check'")


def _table_point(pixel: np.ndarray, camera: CameraInfo, table: float) -> np.ndarray | None:
    """Where the ray through ``pixel`` meets the plane z = ``table`` (robot frame); None if it never does."""
    pose = np.asarray(camera.pose, dtype=np.float64)
    ray = pose[:3, :3] @ np.array([(pixel[0] - camera.cx) / camera.fx, (pixel[1] - camera.cy) / camera.fy, 1.0])
    if abs(ray[2]) < 1e-12:
        return None
    t = (table - pose[2, 3]) / ray[2]
    return pose[:3, 3] + t * ray if t > 0 else None


def _not_in_view(count: int, cal: Calibration) -> CalibrationError:
    ws = cal.workspace
    message = (f"only {count} depth points of the frame fall inside the workspace (x {list(ws.x)}, y {list(ws.y)} m; "
               f"at least {MIN_WORKSPACE_POINTS} are needed): the camera does not see it")
    where = np.asarray(cal.camera_to_robot, dtype=np.float64)[:3, 3]
    if np.abs(where).max() > MAX_CAMERA_DISTANCE:
        at = ", ".join(f"{v:g}" for v in where)
        return CalibrationError(f"{message}; the camera sits at ({at}) from the robot base, which reads as "
                                "millimetres", source=cal.source, field="camera_to_robot",
                                fix="write the camera_to_robot translation in metres (0.5, not 500), then run "
                                    "'iosg calibrate table' to fit the table height")
    return CalibrationError(message, source=cal.source, field="workspace",
                            fix="give workspace x and y in metres in the robot frame, where the camera looks (and "
                                "check camera_to_robot: metres, not millimetres), then run 'iosg calibrate table' to "
                                "fit the table height")
