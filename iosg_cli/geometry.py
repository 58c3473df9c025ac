"""Pure geometry: pixel <-> world, RGB-D -> heightmaps, rotations.

No simulator here: everything is a function of arrays, camera parameters and
the workspace, so the same code serves the simulator and a real camera.
"""

from __future__ import annotations

import math

import numpy as np

from iosg_cli.types import DEFAULT_NUM_ROTATIONS, Action, CameraInfo, Heightmaps, Primitive, Workspace


# ---------------------------------------------------------------- pixels <-> world

def pixel_to_world(i: float, j: float, ws: Workspace) -> tuple[float, float]:
    """Heightmap pixel (row i, col j) -> world (x, y)."""
    return ws.x[0] + j * ws.resolution, ws.y[0] + i * ws.resolution


def world_to_pixel(x: float, y: float, ws: Workspace) -> tuple[int, int]:
    """World (x, y) -> heightmap pixel (row i, col j) (floor binning, may be outside)."""
    return int(math.floor((y - ws.y[0]) / ws.resolution)), int(math.floor((x - ws.x[0]) / ws.resolution))


def rotation_angle(r: int, num_rotations: int) -> float:
    """Yaw of rotation index r: theta = r * 2 pi / K."""
    return float(r) * 2.0 * math.pi / num_rotations


def rotation_index(theta: float, num_rotations: int) -> int:
    """Nearest rotation index for yaw ``theta`` (radians)."""
    return int(round(theta / (2.0 * math.pi / num_rotations))) % num_rotations


# ---------------------------------------------------------------- camera geometry

def intrinsics_from_fov(width: int, height: int, fov_y_deg: float) -> tuple[float, float, float, float]:
    """(fx, fy, cx, cy) of a pinhole camera with vertical field of view ``fov_y_deg``."""
    fy = 0.5 * height / math.tan(math.radians(fov_y_deg) / 2.0)
    return fy, fy, (width - 1) / 2.0, (height - 1) / 2.0


def look_at_pose(eye, target, up) -> np.ndarray:
    """Camera-to-world pose (OpenCV axes: x right, y down, z forward)."""
    eye, target, up = (np.asarray(v, dtype=np.float64) for v in (eye, target, up))
    forward = target - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, up)
    norm = np.linalg.norm(right)
    if norm < 1e-9:
        raise ValueError("camera 'up' vector is parallel to the viewing direction")
    right /= norm
    down = np.cross(forward, right)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = right, down, forward, eye
    return pose


def depth_to_points(depth: np.ndarray, camera: CameraInfo) -> np.ndarray:
    """Back-project a z-depth image to world points, shape (h*w, 3)."""
    h, w = depth.shape
    u = np.arange(w, dtype=np.float32)[None, :]
    v = np.arange(h, dtype=np.float32)[:, None]
    z = depth.astype(np.float32)
    x = (u - camera.cx) / camera.fx * z
    y = (v - camera.cy) / camera.fy * z
    pts = np.stack([x, np.broadcast_to(y, z.shape), z], axis=-1).reshape(-1, 3)
    rot = camera.pose[:3, :3].astype(np.float32)
    return pts @ rot.T + camera.pose[:3, 3].astype(np.float32)


def world_to_image(points: np.ndarray, camera: CameraInfo) -> tuple[np.ndarray, np.ndarray]:
    """Project world points (N, 3) into the image: (pixels (N, 2) as (u, v), z-depth (N,)); the inverse of
    :func:`depth_to_points`."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    pose = np.asarray(camera.pose, dtype=np.float64)
    cam = (pts - pose[:3, 3]) @ pose[:3, :3]
    z = cam[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = np.stack([camera.fx * cam[:, 0] / z + camera.cx, camera.fy * cam[:, 1] / z + camera.cy], axis=1)
    return uv, z


def validate_depth(depth: np.ndarray, name: str = "depth") -> np.ndarray:
    """Check a depth image: 2-D, finite where valid, not empty. Returns float32 depth.

    NaN, inf and non-positive values mark missing measurements (as real
    sensors report them); an image with no valid pixel is an error.
    """
    depth = np.asarray(depth)
    if depth.ndim != 2:
        raise ValueError(f"{name} must be a 2-D image, got shape {depth.shape}")
    if depth.size == 0:
        raise ValueError(f"{name} is empty (shape {depth.shape}); pass a non-empty depth image")
    depth = depth.astype(np.float32)
    valid = np.isfinite(depth) & (depth > 0)
    if not valid.any():
        raise ValueError(f"{name} has no valid pixel (all NaN, inf or <= 0); check the camera stream")
    return np.where(valid, depth, 0.0).astype(np.float32)


# ---------------------------------------------------------------- heightmaps

def project_heightmaps(rgb: np.ndarray, depth: np.ndarray, camera: CameraInfo, ws: Workspace) -> Heightmaps:
    """Orthographic projection of an RGB-D image onto the workspace grid.

    Each cell keeps its highest point (the surface seen from above). Cells no
    point falls in are empty: height 0 (the table) and colour black; their
    ``source`` is -1. Any other per-pixel map can be projected the same way
    with :func:`project_map`.
    """
    depth = validate_depth(depth)
    if rgb.shape[:2] != depth.shape:
        raise ValueError(f"rgb shape {rgb.shape[:2]} differs from depth shape {depth.shape}")
    pts = depth_to_points(depth, camera)
    rows, cols = ws.shape
    valid = depth.reshape(-1) > 0
    ix = np.floor((pts[:, 0] - ws.x[0]) / ws.resolution).astype(np.int64)
    iy = np.floor((pts[:, 1] - ws.y[0]) / ws.resolution).astype(np.int64)
    z = pts[:, 2] - ws.z[0]
    inside = valid & (ix >= 0) & (ix < cols) & (iy >= 0) & (iy < rows) & (z <= ws.z[1] - ws.z[0])
    src = np.flatnonzero(inside)
    cell = iy[src] * cols + ix[src]
    # highest point per cell: sort by (cell, z) and keep the last of each cell
    order = np.lexsort((z[src], cell))
    cell_sorted = cell[order]
    last = np.ones(cell_sorted.shape[0], dtype=bool)
    last[:-1] = cell_sorted[1:] != cell_sorted[:-1]
    source = np.full(rows * cols, -1, dtype=np.int64)
    source[cell_sorted[last]] = src[order][last]
    source = source.reshape(rows, cols)
    height = np.zeros((rows, cols), dtype=np.float32)
    filled = source >= 0
    height[filled] = np.clip(z[source[filled]], 0.0, None)
    color = project_map(rgb[..., :3], source, fill=0).astype(np.uint8)
    return Heightmaps(color=color, depth=height, source=source)


def project_map(values: np.ndarray, source: np.ndarray, fill=0) -> np.ndarray:
    """Project a per-camera-pixel map, (h, w) or (h, w, C), with a heightmap's ``source``."""
    values = np.asarray(values)
    if values.ndim < 2:
        raise ValueError(f"expected an image of shape (h, w[, C]), got {values.shape}")
    flat = values.reshape(values.shape[0] * values.shape[1], *values.shape[2:])
    out = np.full(source.shape + flat.shape[1:], fill, dtype=flat.dtype)
    filled = source >= 0
    out[filled] = flat[source[filled]]
    return out


# ---------------------------------------------------------------- rotations of maps

def rotate_map(image: np.ndarray, theta: float, interpolation: str = "nearest") -> np.ndarray:
    """Rotate a map by ``theta`` (radians, counter-clockwise in world x-y) about its centre.

    Rows index y and columns x, so a world rotation by theta is a rotation of
    the image by theta in (col, row) coordinates.
    """
    import cv2

    h, w = image.shape[:2]
    centre = ((w - 1) / 2.0, (h - 1) / 2.0)
    # cv2's matrix for angle a maps (col, row) by a rotation of -a, so pass -theta.
    mat = cv2.getRotationMatrix2D(centre, -math.degrees(theta), 1.0)
    flag = cv2.INTER_NEAREST if interpolation == "nearest" else cv2.INTER_LINEAR
    return cv2.warpAffine(image, mat, (w, h), flags=flag, borderMode=cv2.BORDER_CONSTANT, borderValue=0)


def rotated_stack(image: np.ndarray, num_rotations: int, interpolation: str = "nearest") -> np.ndarray:
    """The K rotations of a map, shape (K, H, W[, C]); rotation r is by -theta_r.

    Rotating the map by -theta aligns an action at yaw theta with the +x
    (column) axis, as VPG-style networks expect.
    """
    return np.stack([rotate_map(image, -rotation_angle(r, num_rotations), interpolation)
                     for r in range(num_rotations)])


# ---------------------------------------------------------------- actions

def local_height(depth_hm: np.ndarray, i: int, j: int, radius_px: int) -> float:
    """Max height in a square window around (i, j), clipped to the map."""
    h, w = depth_hm.shape
    i0, i1 = max(0, i - radius_px), min(h, i + radius_px + 1)
    j0, j1 = max(0, j - radius_px), min(w, j + radius_px + 1)
    if i0 >= i1 or j0 >= j1:
        return 0.0
    return float(depth_hm[i0:i1, j0:j1].max())


def action_pose(action: Action, depth_hm: np.ndarray, ws: Workspace) -> tuple[np.ndarray, float]:
    """World position (x, y, surface z) and yaw of an action, derived from the heightmap."""
    h, w = depth_hm.shape
    if not (0 <= action.i < h and 0 <= action.j < w):
        raise ValueError(f"action pixel ({action.i}, {action.j}) is outside the {h}x{w} heightmap")
    x, y = pixel_to_world(action.i, action.j, ws)
    z = float(depth_hm[action.i, action.j]) + ws.z[0]
    return np.array([x, y, z]), action.theta


def make_action(primitive: Primitive | str, r: int, i: int, j: int,
                num_rotations: int = DEFAULT_NUM_ROTATIONS) -> Action:
    return Action(Primitive(primitive), int(r) % num_rotations, int(i), int(j), num_rotations)
