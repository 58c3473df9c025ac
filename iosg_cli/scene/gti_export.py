"""Writing scenes in the GTI / VPG test-case format, with a matching block mesh folder.

Lets users run the project's cases in the prior work's code, and lets the
project check its importer on cases of that format (``benchmarks/``, tests).
With ``frame_seed`` each mesh file's vertices are written turned by an
axis-aligned rotation Q (drawn per file name) while the case keeps the pose of
the block's own frame: like a simulator whose shape frame is not the file's
axes, the case then needs P = Q^T on import (world = R * P * v + t).
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np

from iosg_cli.errors import SceneError
from iosg_cli.fileio import atomic_write_texts
from iosg_cli.scene.colors import PALETTE
from iosg_cli.scene.gti_import import X_OFFSET
from iosg_cli.scene.mesh_frames import AxisRotation, axis_rotations
from iosg_cli.scene.schema import Scene
from iosg_cli.sim.shapes import DEFAULT_SIZES, watertight_obj


def quaternion_to_euler_xyz(q) -> tuple[float, float, float]:
    """(a, b, c) with R = Rx(a) * Ry(b) * Rz(c) for a quaternion (x, y, z, w)."""
    x, y, z, w = q
    r = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])
    # R = Rx Ry Rz: r02 = sin b, r12 = -sin a cos b, r22 = cos a cos b, r01 = -cos b sin c, r00 = cos b cos c
    b = math.asin(max(-1.0, min(1.0, r[0, 2])))
    a = math.atan2(-r[1, 2], r[2, 2])
    c = math.atan2(-r[0, 1], r[0, 0])
    return a, b, c


def _mesh_name(shape: str, size) -> str:
    return f"{shape}_{'x'.join(f'{1000 * s:.0f}' for s in size)}.obj"


def file_rotation(name: str, seed: int) -> AxisRotation:
    """The rotation Q applied to mesh file ``name``'s vertices for ``seed`` (the same in every call)."""
    digest = hashlib.sha256(f"{seed}:{name}".encode()).digest()
    return axis_rotations()[int.from_bytes(digest[:4], "little") % 24]


def _rotated_obj(text: str, q: np.ndarray) -> str:
    lines = []
    for line in text.splitlines():
        parts = line.split()
        if parts and parts[0] == "v":
            x, y, z = q @ np.array([float(v) for v in parts[1:4]])
            line = f"v {x:.6f} {y:.6f} {z:.6f}"
        lines.append(line)
    return "\n".join(lines) + "\n"


def export_gti_case(scene: Scene, case_file: Path, mesh_dir: Path, frame_seed: int | None = None) -> Path:
    """Write ``scene`` (project blocks only) as a GTI case and its meshes into ``mesh_dir``.

    A mesh file already in ``mesh_dir`` is reused when it is the same; one with other content is an error.
    Every object is checked and every text built before the first file is written; if a write fails, the
    files this call created are removed again.
    """
    import pybullet as pb

    lines, meshes = [], {}
    mesh_dir, case_file = Path(mesh_dir), Path(case_file)
    for k, obj in enumerate(scene.objects):
        if not obj.shape:
            raise SceneError("only project blocks can be exported to the GTI format", source=str(scene.source),
                             field=f"objects[{k}]", fix="use 'shape:' objects")
        size = tuple(s * obj.scale for s in (obj.size or DEFAULT_SIZES[obj.shape]))
        name = _mesh_name(obj.shape, size)
        if name not in meshes:
            text = watertight_obj(obj.shape, size)
            if frame_seed is not None:
                text = _rotated_obj(text, file_rotation(name, frame_seed).matrix)
            target = mesh_dir / name
            if target.exists() and (not target.is_file()
                                    or target.read_text(encoding="utf-8", errors="replace") != text):
                raise SceneError(f"{target} exists with other content", source="--mesh-dir",
                                 fix="export into an empty mesh folder (or the one of an earlier export with the "
                                     "same settings)")
            meshes[name] = text
        if obj.target:
            rgb = tuple(int(round(c * 255)) for c in (obj.color or (1.0, 0.0, 0.0)))
            label = next((n for n, v in PALETTE.items() if v == rgb and n != "block"), "red")
        else:
            label = "block"
        quat = obj.quaternion or pb.getQuaternionFromEuler(obj.orientation)
        a, b, c = quaternion_to_euler_xyz(quat)
        x, y, z = obj.position
        lines.append(f"{label} {name} {x - X_OFFSET:.6f} {y:.6f} {z:.6f} {a:.6f} {b:.6f} {c:.6f}")
    writes = [(mesh_dir / name, text) for name, text in meshes.items() if not (mesh_dir / name).exists()]
    writes.append((case_file, "\n".join(lines) + "\n"))
    atomic_write_texts(writes)
    return case_file


def settled_copy(scene: Scene) -> Scene:
    """The scene as the prior work saved its cases: every object at its pose after settling (no jitter)."""
    from dataclasses import replace

    from iosg_cli.scene.schema import JitterSpec
    from iosg_cli.sim.env import TabletopEnv

    with TabletopEnv() as env:
        report = env.load(replace(scene, jitter=JitterSpec(0.0, 0.0)), np.random.default_rng(0), reference=False)
        if not report.valid or len(env.objects) != len(scene.objects):
            raise SceneError("the scene does not settle with all its objects", source=scene.name,
                             fix="export a scene whose objects come to rest on the table")
        poses = {obj.name: env.pose(obj.body) for obj in env.objects.values()}
    objects = []
    for obj in scene.objects:
        pos, quat = poses[obj.name]
        objects.append(replace(obj, position=tuple(round(float(v), 6) for v in pos),
                               quaternion=tuple(float(v) for v in quat)))
    return replace(scene, objects=objects)
