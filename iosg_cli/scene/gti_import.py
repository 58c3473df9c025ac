"""Importer for the test-case text format of GTI / VPG.

One object per line: ``LABEL MESH x y z a b c``. LABEL is a colour name
(``block`` is the grey obstacle; the single coloured object of a GTI case is
the target), MESH a file in the mesh folder the user passes, the position in
that simulator's frame (x in [-0.724, -0.276]: add 1.0 to land in ours) and
the angles Euler angles with R = Rx(a) * Ry(b) * Rz(c).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from iosg_cli.errors import SceneError
from iosg_cli.scene.colors import PALETTE, parse_color
from iosg_cli.scene.schema import ObjectSpec, Scene, TASKS

X_OFFSET = 1.0


@dataclass
class GtiObject:
    line: int
    label: str
    mesh: str
    position: tuple[float, float, float]
    angles: tuple[float, float, float]


def parse_gti_case(path: str | Path) -> list[GtiObject]:
    """Read a case file; errors name the line and the fix."""
    path = Path(path)
    if not path.is_file():
        raise SceneError("test case file not found", source=str(path), fix="check the path to the .txt case")
    objects = []
    for number, raw in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines(), start=1):
        text = raw.strip()
        if not text or text.startswith("#"):
            continue
        parts = text.split()
        if len(parts) != 8:
            raise SceneError(f"expected 8 columns 'LABEL MESH x y z a b c', found {len(parts)}", source=str(path),
                             field=f"line {number}", fix="write one object per line with a label, a mesh and six numbers")
        label, mesh = parts[0].lower(), parts[1]
        if label not in PALETTE:
            raise SceneError(f"unknown label {parts[0]!r}", source=str(path), field=f"line {number}",
                             fix=f"use block or a colour: {', '.join(sorted(PALETTE))}")
        try:
            values = [float(v) for v in parts[2:]]
        except ValueError:
            raise SceneError("position and angles must be numbers", source=str(path), field=f"line {number}",
                             fix="write x y z a b c as decimal numbers") from None
        if not all(math.isfinite(v) for v in values):
            raise SceneError("position and angles must be finite", source=str(path), field=f"line {number}",
                             fix="replace nan / inf values")
        objects.append(GtiObject(number, label, mesh, tuple(values[:3]), tuple(values[3:])))
    if not objects:
        raise SceneError("the case has no objects", source=str(path), fix="give a file with one object per line")
    return objects


def euler_xyz_to_quaternion(a: float, b: float, c: float) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of R = Rx(a) * Ry(b) * Rz(c)."""
    def q_axis(axis, angle):
        s = math.sin(angle / 2)
        v = [0.0, 0.0, 0.0]
        v[axis] = s
        return np.array([*v, math.cos(angle / 2)])

    def mul(q1, q2):
        x1, y1, z1, w1 = q1
        x2, y2, z2, w2 = q2
        return np.array([w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                         w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                         w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
                         w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2])

    q = mul(mul(q_axis(0, a), q_axis(1, b)), q_axis(2, c))
    q /= np.linalg.norm(q)
    return tuple(float(v) for v in q)


def gti_scene(case: str | Path, mesh_dir: str | Path, task: str = "coordination", name: str | None = None,
              target: str | None = None, out_dir: str | Path | None = None, mesh_scale: float = 1.0) -> Scene:
    """Convert a case file into a Scene (mesh paths relative to ``out_dir`` when given)."""
    case, mesh_dir = Path(case), Path(mesh_dir)
    if task not in TASKS:
        raise SceneError(f"unknown task {task!r}", source="--task", fix=f"use one of: {', '.join(TASKS)}")
    if not mesh_dir.is_dir():
        raise SceneError("mesh folder not found", source=str(mesh_dir), fix="pass --mesh-dir with the block meshes")
    objects = parse_gti_case(case)
    coloured = [o for o in objects if o.label != "block"]
    if target is not None:
        if target.isdigit():
            chosen = [o for o in objects if o.line == int(target)]
        else:
            chosen = [o for o in objects if o.label == target.lower()]
        if len(chosen) != 1:
            raise SceneError(f"--target {target!r} matches {len(chosen)} objects", source=str(case),
                             fix="give a line number or a colour that appears exactly once")
        target_obj = chosen[0]
    elif len(coloured) == 1:
        target_obj = coloured[0]
    else:
        raise SceneError(f"the case has {len(coloured)} coloured objects, so the target is ambiguous",
                         source=str(case), fix="pass --target with the target's line number or colour")
    specs = []
    for k, o in enumerate(objects):
        mesh_path = mesh_dir / o.mesh
        if not mesh_path.is_file():
            raise SceneError(f"mesh {o.mesh!r} not found in {mesh_dir}", source=str(case), field=f"line {o.line}",
                             fix="pass --mesh-dir with the folder that holds the case's mesh files")
        shown = os.path.relpath(mesh_path.resolve(), Path(out_dir).resolve()) if out_dir else str(mesh_path.resolve())
        x, y, z = o.position
        specs.append(ObjectSpec(
            name=f"{o.label}{k}", mesh=shown, color=parse_color(o.label), position=(x + X_OFFSET, y, z),
            quaternion=euler_xyz_to_quaternion(*o.angles), scale=mesh_scale, target=o is target_obj))
    return Scene(name=name or case.stem, task=task, objects=specs,
                 description=f"imported from {case.name} (GTI / VPG test-case format)")
