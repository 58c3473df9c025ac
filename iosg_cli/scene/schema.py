"""Scene dataclasses. A scene is what a trial starts from: objects, target, task.

See README "Scene format" for the YAML form; ``loader`` turns YAML into these
classes and reports errors with file, field and fix.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from iosg_cli.sim.camera import CameraSpec
from iosg_cli.sim.textures import TextureSpec
from iosg_cli.types import Workspace

TASKS = ("coordination", "exploration", "search-and-grasp")

# protocol of IOSG and GTI: coordination within 5 motions, search-and-grasp within 15;
# exploration's limit, 2 * n_cluster - 1, is computed from the initial scene.
DEFAULT_MAX_MOTIONS = {"coordination": 5, "search-and-grasp": 15, "exploration": None}


@dataclass
class ObjectSpec:
    """One object: a project block (shape), a mesh file or a URDF file."""

    name: str
    shape: str | None = None
    mesh: str | None = None
    urdf: str | None = None
    size: tuple[float, float, float] | None = None
    color: tuple[float, float, float] | None = None
    texture: TextureSpec | None = None
    position: tuple[float, float, float] = (0.5, 0.0, 0.0)
    orientation: tuple[float, float, float] = (0.0, 0.0, 0.0)   # roll, pitch, yaw (rad), R = Rz Ry Rx
    quaternion: tuple[float, float, float, float] | None = None  # x, y, z, w; overrides orientation
    scale: float = 1.0
    target: bool = False
    mass: float | None = None
    friction: float | None = None
    rest_on_table: bool = False   # ignore position z: drop the object just above the table

    @property
    def kind(self) -> str:
        return "shape" if self.shape else ("mesh" if self.mesh else "urdf")


GENERATOR_LAYOUTS = ("drop", "coordination", "confusing", "exploration")


@dataclass
class GeneratorSpec:
    """Random clutter like the prior work's training: m obstacles and n potential targets dropped."""

    n_obstacles: int = 8
    n_targets: int = 2
    shapes: tuple[str, ...] = ("cube", "cuboid", "cylinder", "half_cylinder", "triangle", "arch")
    target_colors: tuple[str, ...] = ("red", "orange", "yellow", "green", "blue", "indigo", "violet")
    obstacle_colors: tuple[str, ...] = ("block",)
    region: tuple[float, float] = (0.18, 0.18)   # drop area half-extent around the workspace centre
    drop_height: float = 0.15
    object_sets: tuple[str, ...] = ()            # extra URDF folders/files mixed in (e.g. pybullet_data random_urdfs)
    size_jitter: float = 0.15                    # relative random change of block sizes
    layout: str = "drop"                         # drop: the objects above dropped; coordination, confusing or
                                                 # exploration: a case as 'iosg scenes generate' lays out
                                                 # (target packed among blocks in contact), new each episode


@dataclass
class ReferenceSpec:
    """How the target's reference image is made: rendered alone, or read from a file."""

    mode: str = "render"          # render | image
    image: str | None = None
    yaw: float | None = None      # None: random per trial
    size: int = 96                # pixels, square


@dataclass
class JitterSpec:
    """Per-trial perturbation of explicit object poses, so trials of a case differ."""

    position: float = 0.002   # metres, standard deviation in x and y
    yaw: float = 0.02         # radians


@dataclass
class Scene:
    name: str
    task: str = "coordination"
    objects: list[ObjectSpec] = field(default_factory=list)
    generator: GeneratorSpec | None = None
    max_motions: int | None = None
    workspace: Workspace = field(default_factory=Workspace)
    camera: CameraSpec = field(default_factory=CameraSpec)
    reference: ReferenceSpec = field(default_factory=ReferenceSpec)
    jitter: JitterSpec = field(default_factory=JitterSpec)
    description: str = ""
    source: Path | None = None     # the file it came from (paths inside resolve against its folder)

    @property
    def base_dir(self) -> Path:
        return self.source.parent if self.source else Path.cwd()

    def target(self) -> ObjectSpec | None:
        return next((o for o in self.objects if o.target), None)

    def motion_limit(self, n_cluster: int | None = None) -> int:
        """Maximum motions of a trial (the protocol in README)."""
        if self.max_motions is not None:
            return self.max_motions
        default = DEFAULT_MAX_MOTIONS[self.task]
        if default is None:
            return max(1, 2 * (n_cluster or 1) - 1)
        return default
