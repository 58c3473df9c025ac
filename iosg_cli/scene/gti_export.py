"""Writing scenes in the GTI / VPG test-case format, with a matching block mesh folder.

Lets users run the project's cases in the prior work's code, and lets the
project check its importer on cases of that format (``benchmarks/``).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from iosg_cli.errors import SceneError
from iosg_cli.fileio import atomic_write_text
from iosg_cli.scene.colors import PALETTE
from iosg_cli.scene.gti_import import X_OFFSET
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


def export_gti_case(scene: Scene, case_file: Path, mesh_dir: Path) -> Path:
    """Write ``scene`` (project blocks only) as a GTI case and its meshes into ``mesh_dir``."""
    import pybullet as pb

    lines = []
    mesh_dir.mkdir(parents=True, exist_ok=True)
    for k, obj in enumerate(scene.objects):
        if not obj.shape:
            raise SceneError("only project blocks can be exported to the GTI format", source=str(scene.source),
                             field=f"objects[{k}]", fix="use 'shape:' objects")
        size = tuple(s * obj.scale for s in (obj.size or DEFAULT_SIZES[obj.shape]))
        name = _mesh_name(obj.shape, size)
        if not (mesh_dir / name).exists():
            atomic_write_text(mesh_dir / name, watertight_obj(obj.shape, size))
        if obj.target:
            rgb = tuple(int(round(c * 255)) for c in (obj.color or (1.0, 0.0, 0.0)))
            label = next((n for n, v in PALETTE.items() if v == rgb and n != "block"), "red")
        else:
            label = "block"
        quat = obj.quaternion or pb.getQuaternionFromEuler(obj.orientation)
        a, b, c = quaternion_to_euler_xyz(quat)
        x, y, z = obj.position
        lines.append(f"{label} {name} {x - X_OFFSET:.6f} {y:.6f} {z:.6f} {a:.6f} {b:.6f} {c:.6f}")
    return atomic_write_text(case_file, "\n".join(lines) + "\n")
