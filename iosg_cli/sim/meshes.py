"""User meshes given by path: normalised copies and convex decompositions, cached.

A mesh file (OBJ, STL, PLY, ... anything trimesh reads) is scaled, optionally
re-centred on its bounding box, and written as OBJ into the cache. Concave
meshes are decomposed into convex parts with pybullet's VHACD so that arches
and roofs keep their openings; the result is cached by file content.

``check_mesh`` (run by the scene loader and again before preparing) refuses a
file the simulator cannot use: unreadable, empty, flat or with fewer than four
vertices out of one plane (no volume: qhull fails on it), or with more than
``MAX_FACES`` faces (decomposing those takes minutes and gigabytes). We refuse
such meshes rather than simplify them, so the scene says exactly what is simulated.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from iosg_cli.fileio import new_file_mode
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


MAX_FACES = 200_000                  # more takes minutes and gigabytes to decompose
MAX_MESH_BYTES = 100 * 1024 * 1024
FIX_MESH = "give an OBJ, STL or PLY file of a solid: closed, with volume, at least 4 vertices not in one plane"
FIX_FACES = (f"simplify the mesh to at most {MAX_FACES} faces (e.g. Blender's Decimate modifier or "
             "trimesh's simplify_quadric_decimation); a tabletop block needs a few thousand")


@dataclass(frozen=True)
class MeshCheck:
    """What ``check_mesh`` found in a usable mesh file (file units)."""

    faces: int
    vertices: int
    hull_volume: float


def _digest(path: Path, extra: str, data: bytes | None = None) -> str:
    h = hashlib.sha256()
    h.update(path.read_bytes() if data is None else data)
    h.update(extra.encode())
    return h.hexdigest()[:20]


def _read_mesh_bytes(path: Path) -> bytes:
    """The file's bytes, or a clear error for a folder, a missing, unreadable or huge file."""
    if path.is_dir():
        raise SimulationError("is a folder, not a mesh file", source=str(path), fix="give the path of the mesh file")
    try:
        size = path.stat().st_size
        if size > MAX_MESH_BYTES:
            raise SimulationError(f"the mesh file is {size / 1e6:.0f} MB (over {MAX_MESH_BYTES / 1e6:.0f} MB)",
                                  source=str(path), fix=FIX_FACES)
        return path.read_bytes()
    except OSError as exc:
        raise SimulationError(f"cannot read the mesh file ({exc.strerror or exc})", source=str(path),
                              fix="check the path and its permissions") from None


def count_faces(path: Path, data: bytes) -> int | None:
    """Faces of an OBJ, STL or PLY file counted from its text or header, without loading it (None: unknown)."""
    suffix = path.suffix.lower()
    if suffix == ".obj":
        return len(re.findall(rb"(?m)^[ \t]*f[ \t]", data))
    if suffix == ".stl":
        if len(data) >= 84:
            n = int.from_bytes(data[80:84], "little")
            if 84 + 50 * n == len(data):
                return n
        return data.count(b"endfacet")
    if suffix == ".ply":
        found = re.search(rb"element[ \t]+face[ \t]+(\d+)", data[:4096])
        return int(found.group(1)) if found else None
    return None


def load_trimesh(path: Path, data: bytes | None = None):
    """The mesh as trimesh reads it for the simulator; a clear ``SimulationError`` when it cannot be read."""
    import trimesh

    if data is None:
        data = _read_mesh_bytes(path)
    if path.suffix.lower() == ".obj":
        try:
            data.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise SimulationError(f"not a text OBJ file: byte 0x{data[exc.start]:02x} at offset {exc.start} is not "
                                  "UTF-8", source=str(path), fix="export the mesh again as OBJ (UTF-8 text), STL or PLY"
                                  ) from None
    try:
        mesh = trimesh.load(str(path), force="mesh", process=True, skip_materials=True)
    except Exception as exc:  # trimesh raises many types for bad files
        raise SimulationError(f"cannot read mesh: {_first_line(exc)}", source=str(path), fix=FIX_MESH) from None
    if mesh is None or len(getattr(mesh, "faces", [])) == 0:
        raise SimulationError("the mesh has no faces", source=str(path), fix="give a mesh file with triangles")
    return mesh


def _first_line(exc: Exception) -> str:
    text = str(exc).strip()
    text = text.splitlines()[0] if text else type(exc).__name__
    return text if len(text) <= 200 else text[:200] + "..."


def mesh_problem(mesh) -> str | None:
    """Why the simulator cannot use a loaded mesh (flat, too few vertices, no volume), or None."""
    points = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces)
    if len(faces) > MAX_FACES:
        return f"has {len(faces)} faces (over {MAX_FACES})"
    if not np.isfinite(points).all():
        return "has vertices that are not finite numbers (nan or inf)"
    points = np.unique(points[np.unique(faces)], axis=0)
    if len(points) < 4:
        return f"has only {len(points)} distinct vertices: a solid needs at least 4 that are not in one plane"
    spread = np.linalg.svd(points - points.mean(axis=0), compute_uv=False)
    if spread[2] <= 1e-6 * spread[0]:
        return "is flat: all its vertices lie in one plane, so it has no volume"
    try:
        volume = float(mesh.convex_hull.volume)
    except Exception as exc:  # qhull's errors for degenerate input
        return f"has no usable convex hull ({_first_line(exc)})"
    if not volume > 1e-9 * float(np.ptp(points, axis=0).max()) ** 3:
        return "has no volume"
    return None


def check_mesh(path: str | Path, cache_dir: Path | None = None, data: bytes | None = None) -> MeshCheck:
    """Load a mesh file as the simulator will and refuse one it cannot use; cached by content.

    ``data`` is the file's bytes when the caller has read them already. Raises ``SimulationError`` naming the
    file, the problem and the fix.
    """
    path = Path(path)
    data = _read_mesh_bytes(path) if data is None else data
    record = Path(cache_dir or default_cache_dir()) / "meshes" / f"{_digest(path, f'check:{MAX_FACES}:v1', data)}.json"
    try:
        return MeshCheck(**json.loads(record.read_text()))
    except (OSError, ValueError, TypeError):
        pass
    counted = count_faces(path, data)
    if counted is not None and counted > MAX_FACES:
        raise SimulationError(f"the mesh has {counted} faces (over {MAX_FACES})", source=str(path), fix=FIX_FACES)
    mesh = load_trimesh(path, data)
    problem = mesh_problem(mesh)
    if problem:
        raise SimulationError(f"the mesh {problem}", source=str(path),
                              fix=FIX_FACES if problem.endswith(f"(over {MAX_FACES})") else FIX_MESH)
    found = MeshCheck(int(len(mesh.faces)), int(len(mesh.vertices)), float(mesh.convex_hull.volume))
    try:
        from iosg_cli.fileio import atomic_write_text

        atomic_write_text(record, json.dumps(asdict(found)))
    except OSError:   # a read-only cache: the check is only slower next time
        pass
    return found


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
    data = _read_mesh_bytes(path)                # read once for the check, the cache key and the load
    check_mesh(path, cache_dir, data)            # clear errors before qhull or a decomposition sees the mesh
    cache = Path(cache_dir or default_cache_dir()) / "meshes"
    key = _digest(path, f"{scale}:{recenter}:{auto_units}:v2", data)
    visual, collision = cache / f"{key}.obj", cache / f"{key}-collision.obj"
    mesh = load_trimesh(path, data)
    factor = scale * (mesh_unit_scale(float(mesh.extents.max())) if auto_units else 1.0)
    mesh.apply_scale(factor)
    if recenter:
        mesh.apply_translation(-mesh.bounds.mean(axis=0))
    try:
        convex = bool(mesh.is_convex)
        volume = float(abs(mesh.volume)) if mesh.is_watertight else float(mesh.convex_hull.volume)
        if not visual.exists():
            _atomic_export(mesh, visual)
        if not collision.exists():
            if convex:
                _atomic_export(mesh, collision)
            else:
                decompose(mesh, visual, collision)
    except (SimulationError, OSError):
        raise
    except Exception as exc:  # qhull / the decomposition on a mesh the check let through
        raise SimulationError(f"cannot prepare the mesh for the simulator ({_first_line(exc)})", source=str(path),
                              fix=FIX_MESH) from None
    return PreparedMesh(visual, collision, np.asarray(mesh.vertices, dtype=np.float64), volume, convex)


def _atomic_export(mesh, target: Path) -> None:
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=target.parent, suffix=".obj")
    os.close(fd)
    try:
        mesh.export(tmp, file_type="obj", include_texture=False)
        os.chmod(tmp, new_file_mode())          # a plain open()'s mode, not mkstemp's 0600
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
        os.chmod(tmp, new_file_mode())
        os.replace(tmp, target)
    finally:
        for f in (tmp, log):
            if os.path.exists(f):
                os.unlink(f)
