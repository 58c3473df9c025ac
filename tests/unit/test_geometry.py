import math

import numpy as np
import pytest

from iosg_cli import geometry
from iosg_cli.types import Action, CameraInfo, Primitive, Workspace


def test_pixel_world_round_trip():
    ws = Workspace()
    assert ws.shape == (224, 224)
    x, y = geometry.pixel_to_world(10, 20, ws)
    assert x == pytest.approx(0.276 + 20 * 0.002)
    assert y == pytest.approx(-0.224 + 10 * 0.002)
    assert geometry.world_to_pixel(x + 0.001, y + 0.001, ws) == (10, 20)


def test_rotation_index_and_angle():
    assert geometry.rotation_angle(4, 16) == pytest.approx(math.pi / 2)
    assert geometry.rotation_index(math.pi / 2 + 0.05, 16) == 4
    assert geometry.rotation_index(-math.pi / 8, 16) == 15


def _down_camera(width=200, height=150, fov=40.0, height_m=0.75, cx=0.5, cy=0.0) -> CameraInfo:
    fx, fy, ccx, ccy = geometry.intrinsics_from_fov(width, height, fov)
    pose = geometry.look_at_pose((cx, cy, height_m), (cx, cy, 0.0), (1.0, 0.0, 0.0))
    return CameraInfo(width, height, fx, fy, ccx, ccy, pose)


def _box_depth(cam: CameraInfo, box_min, box_max, top: float) -> np.ndarray:
    """Analytic z-depth of a camera looking straight down at a table (z=0) with a box on it."""
    u, v = np.meshgrid(np.arange(cam.width), np.arange(cam.height))
    rays = np.stack([(u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, np.ones_like(u, dtype=float)], -1)
    rot, eye = cam.pose[:3, :3], cam.pose[:3, 3]
    world_dirs = rays @ rot.T
    depth = np.empty(u.shape)
    t_top = (top - eye[2]) / world_dirs[..., 2]
    hit = eye + world_dirs * t_top[..., None]
    on_box = ((hit[..., 0] >= box_min[0]) & (hit[..., 0] <= box_max[0]) &
              (hit[..., 1] >= box_min[1]) & (hit[..., 1] <= box_max[1]))
    t_table = (0.0 - eye[2]) / world_dirs[..., 2]
    depth[:] = np.where(on_box, t_top, t_table)   # z-depth == t because ray z-component is 1
    return depth.astype(np.float32)


def test_heightmap_of_analytic_box():
    ws = Workspace()
    cam = _down_camera(width=480, height=360)
    box_min, box_max, top = (0.46, -0.03), (0.54, 0.01), 0.05
    depth = _box_depth(cam, box_min, box_max, top)
    rgb = np.zeros(depth.shape + (3,), dtype=np.uint8)
    hm = geometry.project_heightmaps(rgb, depth, cam, ws)
    assert hm.depth.max() == pytest.approx(top, abs=1e-4)
    rows, cols = np.nonzero(hm.depth > 0.04)
    # 8 cm along x -> 40 columns, 4 cm along y -> 20 rows, within a pixel
    assert abs((cols.max() - cols.min() + 1) - 40) <= 1
    assert abs((rows.max() - rows.min() + 1) - 20) <= 1
    i0, j0 = geometry.world_to_pixel(box_min[0], box_min[1], ws)
    assert abs(rows.min() - i0) <= 1 and abs(cols.min() - j0) <= 1
    # the table around it is at height 0
    assert hm.depth[5, 5] == pytest.approx(0.0, abs=1e-5)


def test_project_map_follows_the_same_cells():
    ws = Workspace()
    cam = _down_camera(width=480, height=360)
    depth = _box_depth(cam, (0.46, -0.03), (0.54, 0.01), 0.05)
    label = (depth < 0.74).astype(np.int64)      # 1 on the box top
    hm = geometry.project_heightmaps(np.zeros(depth.shape + (3,), np.uint8), depth, cam, ws)
    projected = geometry.project_map(label, hm.source, fill=-1)
    assert np.array_equal(projected == 1, hm.depth > 0.04)


def test_bad_depth_is_refused():
    ws = Workspace()
    cam = _down_camera()
    rgb = np.zeros((150, 200, 3), np.uint8)
    with pytest.raises(ValueError, match="no valid pixel"):
        geometry.project_heightmaps(rgb, np.full((150, 200), np.nan, np.float32), cam, ws)
    with pytest.raises(ValueError, match="empty"):
        geometry.validate_depth(np.zeros((0, 0)))
    with pytest.raises(ValueError, match="2-D"):
        geometry.validate_depth(np.zeros((3, 3, 3)))
    with pytest.raises(ValueError, match="differs"):
        geometry.project_heightmaps(rgb[:10], np.ones((150, 200), np.float32), cam, ws)


def test_nan_pixels_are_holes_not_points():
    ws = Workspace()
    cam = _down_camera(width=480, height=360)
    depth = _box_depth(cam, (0.46, -0.03), (0.54, 0.01), 0.05)
    depth[:, :240] = np.nan
    hm = geometry.project_heightmaps(np.zeros(depth.shape + (3,), np.uint8), depth, cam, ws)
    assert np.isfinite(hm.depth).all()
    assert (hm.source == -1).sum() > 0.3 * hm.source.size


def test_rotate_map_is_counter_clockwise_in_world():
    img = np.zeros((21, 21), np.uint8)
    img[10, 15] = 1          # +x of the centre
    out = geometry.rotate_map(img, math.pi / 2)
    assert tuple(np.argwhere(out)[0]) == (15, 10)   # now +y
    stack = geometry.rotated_stack(img, 4)
    assert stack.shape == (4, 21, 21)
    assert tuple(np.argwhere(stack[1])[0]) == (5, 10)   # rotated by -90 degrees


def test_action_pose_and_bounds():
    ws = Workspace()
    depth = np.zeros(ws.shape, np.float32)
    depth[100, 50] = 0.03
    pos, theta = geometry.action_pose(Action(Primitive.GRASP, 4, 100, 50), depth, ws)
    assert pos[2] == pytest.approx(0.03) and theta == pytest.approx(math.pi / 2)
    with pytest.raises(ValueError, match="outside"):
        geometry.action_pose(Action(Primitive.PUSH, 0, 300, 5), depth, ws)
