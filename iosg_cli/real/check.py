"""Seeing whether a calibration is right: the workspace drawn on the camera image, the heightmaps, and the table
plane fitted to the frame (its height, tilt and residual)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from iosg_cli.geometry import project_heightmaps, world_to_image
from iosg_cli.real.calibration import Calibration
from iosg_cli.real.drivers import CameraError, Intrinsics
from iosg_cli.real.visibility import workspace_corners, workspace_in_image, workspace_in_view
from iosg_cli.types import CameraInfo

CORNER_COLOR = (255, 0, 255)
GRID_COLOR = (0, 255, 255)


@dataclass
class TableFit:
    """The dominant near-horizontal plane among the points above the workspace (robot frame)."""

    height: float             # plane height at the workspace centre, m
    tilt_deg: float           # angle between its normal and the robot's z axis
    rms: float                # RMS distance of its inliers to it, m
    inliers: float            # fraction of the workspace points on it
    offset: float             # height - the calibration's table height, m

    def to_dict(self) -> dict:
        return {k: round(float(getattr(self, k)), 6) for k in ("height", "tilt_deg", "rms", "inliers", "offset")}


@dataclass
class CheckResult:
    image: np.ndarray
    corners: dict = field(default_factory=dict)      # corner name -> (u, v) drawn, None when off the image
    table: TableFit | None = None
    depth_repair: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"corners_px": {k: (None if v is None else [round(float(c), 2) for c in v])
                               for k, v in self.corners.items()},
                "table": self.table.to_dict() if self.table else None, "depth_repair": self.depth_repair}


def fit_table(depth: np.ndarray, camera: CameraInfo, cal: Calibration, threshold: float = 0.003,
              iterations: int = 300, seed: int = 0) -> TableFit:
    """RANSAC plane fit (normal within 30 degrees of vertical) on the points above the workspace, refined by
    least squares on its inliers. A frame or a camera that does not see the whole workspace is refused
    (``workspace_in_view``, ``workspace_in_image``)."""
    pts = workspace_in_view(depth, camera, cal)
    workspace_in_image(camera, cal)
    return _fit_plane(pts, cal, threshold, iterations, seed)


def _fit_plane(pts: np.ndarray, cal: Calibration, threshold: float = 0.003, iterations: int = 300,
               seed: int = 0) -> TableFit:
    """``fit_table`` on the workspace's points (robot frame, (n, 3)), already checked."""
    ws = cal.workspace
    rng = np.random.default_rng(seed)
    sample = pts[rng.choice(len(pts), size=min(len(pts), 20000), replace=False)]
    best, best_count = None, -1
    for _ in range(iterations):
        a, b, c = sample[rng.choice(len(sample), 3, replace=False)]
        n = np.cross(b - a, c - a)
        norm = np.linalg.norm(n)
        if norm < 1e-12:
            continue
        n /= norm
        if abs(n[2]) < np.cos(np.radians(30)):
            continue
        count = int((np.abs((sample - a) @ n) < threshold).sum())
        if count > best_count:
            best, best_count = (a, n), count
    if best is None:
        raise CameraError("no horizontal plane found in the workspace", source=cal.source, field="camera_to_robot",
                          fix="check that the camera-to-robot rotation makes the table horizontal")
    a, n = best
    inliers = pts[np.abs((pts - a) @ n) < threshold]
    centroid = inliers.mean(axis=0)
    _, _, vt = np.linalg.svd(inliers - centroid, full_matrices=False)
    n = vt[2] if vt[2][2] > 0 else -vt[2]
    dist = (inliers - centroid) @ n
    cx, cy = ws.center
    height = centroid[2] - (n[0] * (cx - centroid[0]) + n[1] * (cy - centroid[1])) / n[2]
    return TableFit(float(height), float(np.degrees(np.arccos(min(1.0, abs(n[2]))))),
                    float(np.sqrt(np.mean(dist ** 2))), float(len(inliers)) / len(pts),
                    float(height - cal.table_height))


def _draw_workspace(rgb: np.ndarray, camera: CameraInfo, cal: Calibration, step: float = 0.05) -> tuple[np.ndarray, dict]:
    import cv2

    out = rgb.copy()
    ws, z = cal.workspace, cal.table_height
    h, w = out.shape[:2]

    def pixel(p):
        uv, depth = world_to_image(np.asarray(p)[None], camera)
        return None if depth[0] <= 0 or not np.isfinite(uv).all() else uv[0]

    for x in np.arange(ws.x[0], ws.x[1] + 1e-9, step).tolist() + [ws.x[1]]:
        a, b = pixel([x, ws.y[0], z]), pixel([x, ws.y[1], z])
        if a is not None and b is not None:
            cv2.line(out, tuple(int(round(v)) for v in a), tuple(int(round(v)) for v in b), GRID_COLOR, 1, cv2.LINE_AA)
    for y in np.arange(ws.y[0], ws.y[1] + 1e-9, step).tolist() + [ws.y[1]]:
        a, b = pixel([ws.x[0], y, z]), pixel([ws.x[1], y, z])
        if a is not None and b is not None:
            cv2.line(out, tuple(int(round(v)) for v in a), tuple(int(round(v)) for v in b), GRID_COLOR, 1, cv2.LINE_AA)
    corners = {}
    for name, p in workspace_corners(cal).items():
        uv = pixel(p)
        inside = uv is not None and 0 <= uv[0] < w and 0 <= uv[1] < h
        corners[name] = (float(uv[0]), float(uv[1])) if inside else None
        if inside:
            centre = (int(round(uv[0])), int(round(uv[1])))
            cv2.circle(out, centre, 4, CORNER_COLOR, -1)
            cv2.putText(out, name, (min(centre[0] + 6, w - 90), max(centre[1] - 6, 12)), cv2.FONT_HERSHEY_SIMPLEX,
                        0.35, CORNER_COLOR, 1, cv2.LINE_AA)
    return out, corners


def calibration_check(rgb: np.ndarray, depth: np.ndarray, intrinsics: Intrinsics, cal: Calibration,
                      depth_repair: dict | None = None) -> CheckResult:
    """The check picture: camera image with the workspace grid and corners, colour and depth heightmaps, and the
    table fit written under them. A frame or a camera that does not see the whole workspace is refused
    (``workspace_in_view``, ``workspace_in_image``)."""
    import cv2

    from iosg_cli.evaluation.record import depth_colormap, _fit, _label

    camera = cal.camera_info(intrinsics)
    pts = workspace_in_view(depth, camera, cal)
    workspace_in_image(camera, cal)
    drawn, corners = _draw_workspace(rgb, camera, cal)
    try:
        table = _fit_plane(pts, cal)
    except CameraError:
        table = None
    hms = project_heightmaps(rgb, depth, camera, cal.workspace)
    height = 280
    tiles = [_label(_fit(drawn, height), "camera + workspace"), _label(_fit(hms.color, height), "colour heightmap"),
             _label(_fit(depth_colormap(hms.depth), height), "depth heightmap")]
    gap = np.full((height, 4, 3), 255, np.uint8)
    row = np.concatenate([tiles[0], gap, tiles[1], gap, tiles[2]], axis=1)
    text = np.zeros((40, row.shape[1], 3), np.uint8)
    line = ("table plane: none found" if table is None else
            f"table plane: {table.height * 1000:.1f} mm at the centre (calibration {cal.table_height * 1000:.1f} mm, "
            f"off by {table.offset * 1000:+.1f} mm), tilt {table.tilt_deg:.2f} deg, residual {table.rms * 1000:.2f} mm")
    missing = sum(v is None for v in corners.values())
    cv2.putText(text, line + (f"; {missing} corner(s) off the image" if missing else ""), (6, 25),
                cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
    image = np.concatenate([row, text], axis=0)
    return CheckResult(image, corners, table, dict(depth_repair or {}))


def capture_for_check(camera, cal: Calibration):
    """One frame of ``camera`` for a calibration check, as ``run-real`` would see it: (intrinsics, rgb, depth with
    small holes filled, the repair report). The camera is closed afterwards."""
    from iosg_cli.real.env import check_frame, prepare_depth, resolve_intrinsics, workspace_region

    try:
        intrinsics = resolve_intrinsics(cal, camera)
        rgb, depth = check_frame(camera.capture(), intrinsics, f"camera {camera.name}")
    finally:
        camera.close()
    depth, repair = prepare_depth(depth, cal, workspace_region(intrinsics, cal), f"camera {camera.name}")
    return intrinsics, rgb, depth, repair


__all__ = ["calibration_check", "fit_table", "TableFit", "CheckResult", "workspace_corners", "capture_for_check"]
