"""The fixed RGB-D camera: pose and intrinsics -> pybullet matrices -> images."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from iosg_cli.geometry import intrinsics_from_fov, look_at_pose
from iosg_cli.types import CameraInfo


@dataclass(frozen=True)
class CameraSpec:
    """Where the camera is and what it sees. Defaults: 0.75 m above the workspace centre."""

    eye: tuple[float, float, float] = (0.5, 0.0, 0.75)
    target: tuple[float, float, float] = (0.5, 0.0, 0.0)
    up: tuple[float, float, float] = (1.0, 0.0, 0.0)
    fov_deg: float = 40.0
    width: int = 480
    height: int = 360
    near: float = 0.05
    far: float = 2.0

    def info(self) -> CameraInfo:
        fx, fy, cx, cy = intrinsics_from_fov(self.width, self.height, self.fov_deg)
        return CameraInfo(self.width, self.height, fx, fy, cx, cy,
                          look_at_pose(self.eye, self.target, self.up), self.near, self.far)


def render(client, spec: CameraSpec, light_direction=(0.3, 0.2, 1.0)):
    """Render (rgb uint8 (h, w, 3), depth float32 metres (h, w), seg int32 body ids (h, w))."""
    view = client.computeViewMatrix(spec.eye, spec.target, spec.up)
    proj = client.computeProjectionMatrixFOV(spec.fov_deg, spec.width / spec.height, spec.near, spec.far)
    _, _, rgba, zbuf, seg = client.getCameraImage(
        spec.width, spec.height, view, proj, renderer=client.ER_TINY_RENDERER,
        lightDirection=light_direction, shadow=0)
    rgb = np.asarray(rgba, dtype=np.uint8).reshape(spec.height, spec.width, 4)[..., :3].copy()
    zbuf = np.asarray(zbuf, dtype=np.float32).reshape(spec.height, spec.width)
    depth = spec.far * spec.near / (spec.far - (spec.far - spec.near) * zbuf)
    seg = np.asarray(seg, dtype=np.int64).reshape(spec.height, spec.width)
    seg = np.where(seg >= 0, seg & ((1 << 24) - 1), -1)
    return rgb, depth.astype(np.float32), seg
