"""User meshes given by path: normalised copies and convex decompositions, cached.

A mesh file (OBJ, STL, PLY, ... anything trimesh reads) is scaled, optionally
re-centred on its bounding box, and written as OBJ into the cache. Concave
meshes are decomposed into convex parts with pybullet's VHACD so that arches
and roofs keep their openings; the result is cached by file content.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from iosg_cli.errors import SimulationError


@dataclass(frozen=True)
class PreparedMesh:
    visual: Path
    collision: Path
    vertices: np.ndarray     # normalised vertices (for footprints)
    volume: float
    convex: bool


def default_cache_dir() -> Path:
    """``$IOSG_CACHE``, else ``$XDG_CACHE_HOME/iosg``, else ``~/.cache/iosg``."""
    env = os.environ.get("IOSG_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "iosg"


def _digest(path: Path, extra: str) -> str:
    h = hashlib.sha256()
    h.update(path.read_bytes())
    h.update(extra.encode())
    return h.hexdigest()[:20]


def load_trimesh(path: Path):
    import trimesh

    try:
        mesh = trimesh.load(str(path), force="mesh", process=True, skip_materials=True)
    except Exception as exc:  # trimesh raises many types for bad files
        raise SimulationError(f"cannot read mesh: {exc}", source=str(path),
                              fix="give an OBJ, STL or PLY file with at least one face") from None
    if mesh is None or len(getattr(mesh, "faces", [])) == 0:
        raise SimulationError("mesh has no faces", source=str(path), fix="give a mesh file with triangles")
    return mesh


def mesh_unit_scale(extent: float) -> float:
    """Guess a unit conversion to metres from a mesh's largest extent (mm and cm files)."""
    if extent > 20.0:
        return 0.001
    if extent > 2.0:
        return 0.01
    return 1.0


def prepare_mesh(path: str | Path, scale: float = 1.0, cache_dir: Path | None = None,
                 recenter: bool = True, auto_units: bool = True) -> PreparedMesh:
    """Normalise a mesh file and decompose it if concave; results are cached."""
    path = Path(path)
    cache = Path(cache_dir or default_cache_dir()) / "meshes"
    key = _digest(path, f"{scale}:{recenter}:{auto_units}:v2")
    visual, collision = cache / f"{key}.obj", cache / f"{key}-collision.obj"
    mesh = load_trimesh(path)
    factor = scale * (mesh_unit_scale(float(mesh.extents.max())) if auto_units else 1.0)
    mesh.apply_scale(factor)
    if recenter:
        mesh.apply_translation(-mesh.bounds.mean(axis=0))
    convex = bool(mesh.is_convex)
    volume = float(abs(mesh.volume)) if mesh.is_watertight else float(mesh.convex_hull.volume)
    if not visual.exists():
        _atomic_export(mesh, visual)
    if not collision.exists():
        if convex:
            _atomic_export(mesh, collision)
        else:
            decompose(mesh, visual, collision)
    return PreparedMesh(visual, collision, np.asarray(mesh.vertices, dtype=np.float64), volume, convex)


def _atomic_export(mesh, target: Path) -> None:
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=target.parent, suffix=".obj")
    os.close(fd)
    try:
        mesh.export(tmp, file_type="obj", include_texture=False)
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def decompose(mesh, source: Path, target: Path) -> None:
    """Convex parts of a concave mesh as a multi-object OBJ (pybullet makes one hull per object).

    CoACD (collision-aware decomposition) keeps openings such as an arch's;
    pybullet's VHACD is the fallback when CoACD is not installed.
    """
    try:
        import coacd
    except ImportError:
        _vhacd(source, target)
        return
    coacd.set_log_level("error")
    parts = coacd.run_coacd(coacd.Mesh(np.asarray(mesh.vertices), np.asarray(mesh.faces)), threshold=0.02, seed=0)
    lines, offset = [], 0
    for k, (verts, faces) in enumerate(parts):
        lines.append(f"o part{k}")
        lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in verts]
        lines += [f"f {a + 1 + offset} {b + 1 + offset} {c + 1 + offset}" for a, b, c in faces]
        offset += len(verts)
    from iosg_cli.fileio import atomic_write_text

    atomic_write_text(target, "\n".join(lines) + "\n")


def _vhacd(source: Path, target: Path) -> None:
    """Convex decomposition with pybullet's VHACD, written atomically."""
    import pybullet as pb

    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=target.parent, suffix=".obj")
    os.close(fd)
    log = tmp + ".log"
    try:
        from iosg_cli.sim.client import _silenced_stdout

        with _silenced_stdout():
            client = pb.connect(pb.DIRECT)
            try:
                pb.vhacd(str(source), tmp, log, resolution=200000, concavity=0.0015, maxNumVerticesPerCH=64,
                         minVolumePerCH=0.0001, physicsClientId=client)
            finally:
                pb.disconnect(client)
        if os.path.getsize(tmp) == 0:
            raise SimulationError("convex decomposition produced nothing", source=str(source),
                                  fix="check that the mesh is closed and not degenerate")
        os.replace(tmp, target)
    finally:
        for f in (tmp, log):
            if os.path.exists(f):
                os.unlink(f)
