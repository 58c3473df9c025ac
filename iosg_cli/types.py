"""Plain data passed between the parts of a decision (no simulator handles)."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np

DEFAULT_NUM_ROTATIONS = 16   # K: rotation r has yaw r * 2*pi / K (DESIGN.md, Conventions); the one default

@dataclass(frozen=True)
class Workspace:
    """Axis-aligned workspace box in the world frame (metres).

    Heightmap pixel (row i, col j) <-> world x = x[0] + j * resolution,
    y = y[0] + i * resolution (README, Conventions).
    """

    x: tuple[float, float] = (0.276, 0.724)
    y: tuple[float, float] = (-0.224, 0.224)
    z: tuple[float, float] = (0.0, 0.4)
    resolution: float = 0.002

    @property
    def shape(self) -> tuple[int, int]:
        """Heightmap shape (rows, cols)."""
        rows = int(round((self.y[1] - self.y[0]) / self.resolution))
        cols = int(round((self.x[1] - self.x[0]) / self.resolution))
        return rows, cols

    @property
    def center(self) -> tuple[float, float]:
        return (0.5 * (self.x[0] + self.x[1]), 0.5 * (self.y[0] + self.y[1]))

    def contains_xy(self, x: float, y: float, margin: float = 0.0) -> bool:
        return (self.x[0] - margin <= x <= self.x[1] + margin
                and self.y[0] - margin <= y <= self.y[1] + margin)

    def pixels_for_area(self, area_m2: float) -> int:
        """Number of heightmap pixels covering ``area_m2`` square metres."""
        return int(round(area_m2 / (self.resolution ** 2)))


@dataclass(frozen=True)
class CameraInfo:
    """Pinhole camera: OpenCV intrinsics and the camera-to-world pose.

    ``pose`` is a 4x4 matrix mapping camera coordinates (x right, y down,
    z forward) to the world frame. Depth images hold z-depth in metres.
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    pose: np.ndarray
    near: float = 0.05
    far: float = 2.0

    @property
    def intrinsics(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


class Primitive(str, enum.Enum):
    PUSH = "push"
    GRASP = "grasp"


@dataclass(frozen=True)
class Action:
    """A motion primitive at heightmap pixel (i, j) and rotation index r.

    The world pose is derived from the heightmap (``geometry.action_pose``),
    never stored here.
    """

    primitive: Primitive
    r: int
    i: int
    j: int
    num_rotations: int = DEFAULT_NUM_ROTATIONS

    @property
    def theta(self) -> float:
        return float(self.r) * 2.0 * np.pi / self.num_rotations

    def to_dict(self) -> dict:
        return {"primitive": self.primitive.value, "r": int(self.r), "i": int(self.i),
                "j": int(self.j), "num_rotations": int(self.num_rotations)}


@dataclass
class Heightmaps:
    """Orthographic top-down maps on the workspace grid."""

    color: np.ndarray   # (H, W, 3) uint8
    depth: np.ndarray   # (H, W) float32, metres above the table
    source: np.ndarray  # (H, W) int64, camera pixel index each cell came from, -1 if empty


@dataclass
class GroundTruth:
    """What only a simulator knows (``TruthSource.truth()``); never part of an Observation."""

    segmentation: np.ndarray        # camera-image object ids, -1 background
    seg_heightmap: np.ndarray       # object id per heightmap cell, -1 table/none
    target_id: int | None
    target_footprint: np.ndarray    # bool (H, W): cells under the target, hidden or not
    object_ids: list[int] = field(default_factory=list)


@dataclass
class ReferenceView:
    """The target's reference image: RGB, depth (zeros when unknown) and the target's mask in it."""

    rgb: np.ndarray
    depth: np.ndarray
    mask: np.ndarray


@dataclass
class Observation:
    """One look at the scene, as a real robot has it: camera images, heightmaps, reference image, S."""

    rgb: np.ndarray                 # (h, w, 3) uint8
    depth: np.ndarray               # (h, w) float32 metres
    camera: CameraInfo
    heightmaps: Heightmaps
    workspace: Workspace
    reference: np.ndarray | None = None   # (h, w, 3) uint8 picture of the target (for people)
    reference_view: ReferenceView | None = None   # what similarity backends compare against
    similarity: np.ndarray | None = None          # (H, W) S heightmap, when a similarity backend runs
