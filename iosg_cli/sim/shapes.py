"""The project's toy blocks, generated as meshes with an exact convex decomposition.

Every block is a union of convex prisms (a profile polygon extruded along an
axis). The visual mesh is the union of the prisms' surfaces and the collision
shape is the list of prisms, so a concave block (the arch) keeps its opening.
Sizes follow the block sets of VPG / GTI: 2.5 to 10 cm.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from iosg_cli.fileio import atomic_write_text

SHAPES = ("cube", "cuboid", "cylinder", "half_cylinder", "triangle", "arch")

# default outer size (x, y, z) in metres, and the random range used by generators
DEFAULT_SIZES: dict[str, tuple[float, float, float]] = {
    "cube": (0.04, 0.04, 0.04),
    "cuboid": (0.08, 0.04, 0.03),
    "cylinder": (0.04, 0.04, 0.05),
    "half_cylinder": (0.06, 0.05, 0.03),
    "triangle": (0.05, 0.05, 0.04),
    "arch": (0.10, 0.04, 0.05),
}


@dataclass
class ConvexPart:
    vertices: np.ndarray   # (n, 3)
    faces: np.ndarray      # (m, 3) int, counter-clockwise seen from outside
    uvs: np.ndarray        # (n, 2)


@dataclass
class BlockMesh:
    shape: str
    size: tuple[float, float, float]
    parts: list[ConvexPart] = field(default_factory=list)

    @property
    def vertices(self) -> np.ndarray:
        return np.concatenate([p.vertices for p in self.parts])

    def volume(self) -> float:
        return float(sum(_convex_volume(p) for p in self.parts))


def _convex_volume(part: ConvexPart) -> float:
    v = part.vertices
    tri = v[part.faces]
    return abs(float(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum()) / 6.0)


def _prism(profile: np.ndarray, depth: float, axis: str) -> ConvexPart:
    """Extrude a convex counter-clockwise polygon ``profile`` (n, 2) by ``depth``.

    axis 'y': profile in (x, z), extruded along y. axis 'z': profile in (x, y), along z.
    """
    n = len(profile)
    lo, hi = -depth / 2.0, depth / 2.0
    if axis == "y":
        # CCW in (x, z) seen from -y looking +y; the -y cap faces -y.
        a = np.column_stack([profile[:, 0], np.full(n, lo), profile[:, 1]])
        b = np.column_stack([profile[:, 0], np.full(n, hi), profile[:, 1]])
    else:
        a = np.column_stack([profile[:, 0], profile[:, 1], np.full(n, lo)])
        b = np.column_stack([profile[:, 0], profile[:, 1], np.full(n, hi)])
    verts = np.concatenate([a, b])
    faces = []
    for k in range(1, n - 1):           # caps (fan)
        faces.append((0, k + 1, k))
        faces.append((n, n + k, n + k + 1))
    for k in range(n):                   # sides
        k2 = (k + 1) % n
        faces.append((k, k2, n + k2))
        faces.append((k, n + k2, n + k))
    faces = np.array(faces, dtype=np.int64)
    verts = verts.astype(np.float64)
    faces = _orient_outward(verts, faces)
    span = np.ptp(verts, axis=0) + 1e-9
    uvs = (verts[:, :2] - verts[:, :2].min(axis=0)) / span[:2].max()
    if axis == "y":
        uvs = np.column_stack([(verts[:, 0] - verts[:, 0].min()) / span.max(),
                               (verts[:, 2] + verts[:, 1] - (verts[:, 2] + verts[:, 1]).min()) / span.max()])
    return ConvexPart(verts, faces, uvs)


def _orient_outward(verts: np.ndarray, faces: np.ndarray) -> np.ndarray:
    centre = verts.mean(axis=0)
    out = faces.copy()
    for idx, (i, j, k) in enumerate(faces):
        normal = np.cross(verts[j] - verts[i], verts[k] - verts[i])
        if np.dot(normal, verts[i] - centre) < 0:
            out[idx] = (i, k, j)
    return out


def _rect(sx: float, sz: float) -> np.ndarray:
    return np.array([[-sx / 2, -sz / 2], [sx / 2, -sz / 2], [sx / 2, sz / 2], [-sx / 2, sz / 2]])


def make_block(shape: str, size: tuple[float, float, float] | None = None, segments: int = 24) -> BlockMesh:
    """Mesh of a block, centred on its bounding box, resting face down (z up)."""
    if shape not in SHAPES:
        raise ValueError(f"unknown block shape {shape!r}; choose one of {', '.join(SHAPES)}")
    sx, sy, sz = size or DEFAULT_SIZES[shape]
    mesh = BlockMesh(shape, (sx, sy, sz))
    if shape in ("cube", "cuboid"):
        mesh.parts.append(_prism(_rect(sx, sz), sy, "y"))
    elif shape == "cylinder":
        t = np.linspace(0, 2 * math.pi, segments, endpoint=False)
        mesh.parts.append(_prism(np.column_stack([sx / 2 * np.cos(t), sy / 2 * np.sin(t)]), sz, "z"))
    elif shape == "half_cylinder":
        # flat face down, curved face up; profile in (x, z) spans x in [-sx/2, sx/2], z in [-sz/2, sz/2]
        t = np.linspace(0, math.pi, segments // 2 + 1)
        prof = np.column_stack([sx / 2 * np.cos(t), -sz / 2 + sz * np.sin(t)])
        mesh.parts.append(_prism(prof, sy, "y"))
    elif shape == "triangle":
        prof = np.array([[-sx / 2, -sz / 2], [sx / 2, -sz / 2], [0.0, sz / 2]])
        mesh.parts.append(_prism(prof, sy, "y"))
    elif shape == "arch":
        mesh.parts.extend(_arch_parts(sx, sy, sz, segments))
    return mesh


def arch_opening(size: tuple[float, float, float]) -> tuple[float, float]:
    """(width, height) of the arch's opening: straight walls topped by a half disc."""
    sx, _, sz = size
    return 0.5 * sx, 0.6 * sz


def _arch_parts(sx: float, sy: float, sz: float, segments: int) -> list[ConvexPart]:
    """An arch: a box with an opening underneath (walls + half-disc roof), as convex strips."""
    width, height = arch_opening((sx, sy, sz))
    radius = width / 2
    wall = height - radius
    top, bottom = sz / 2, -sz / 2
    parts = [
        _prism(np.array([[-sx / 2, bottom], [-radius, bottom], [-radius, top], [-sx / 2, top]]), sy, "y"),
        _prism(np.array([[radius, bottom], [sx / 2, bottom], [sx / 2, top], [radius, top]]), sy, "y"),
    ]
    n = max(4, segments // 3)
    xs = np.linspace(-radius, radius, n + 1)
    for x0, x1 in zip(xs[:-1], xs[1:]):
        z0 = bottom + wall + math.sqrt(max(radius ** 2 - x0 ** 2, 0.0))
        z1 = bottom + wall + math.sqrt(max(radius ** 2 - x1 ** 2, 0.0))
        prof = np.array([[x0, z0], [x1, z1], [x1, top], [x0, top]])
        parts.append(_prism(prof, sy, "y"))
    return parts


# ---------------------------------------------------------------- OBJ files

def _obj_text(parts: list[ConvexPart], separate: bool) -> str:
    lines = ["# iosg block mesh"]
    offset = 0
    for idx, part in enumerate(parts):
        if separate or idx == 0:
            lines.append(f"o part{idx}")
        lines.extend(f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in part.vertices)
        lines.extend(f"vt {u:.6f} {v:.6f}" for u, v in part.uvs)
        for a, b, c in part.faces + offset + 1:
            lines.append(f"f {a}/{a} {b}/{b} {c}/{c}")
        offset += len(part.vertices)
    return "\n".join(lines) + "\n"


def block_files(mesh: BlockMesh, cache_dir: Path) -> tuple[Path, Path]:
    """Write (visual, collision) OBJ files for a block into the cache; reuse them if present."""
    key = hashlib.sha1(f"{mesh.shape}:{mesh.size}:{len(mesh.parts)}:v2".encode()).hexdigest()[:16]
    folder = Path(cache_dir) / "blocks"
    visual = folder / f"{mesh.shape}-{key}.obj"
    collision = folder / f"{mesh.shape}-{key}-collision.obj"
    if not visual.exists():
        atomic_write_text(visual, _obj_text(mesh.parts, separate=False))
    if not collision.exists():
        atomic_write_text(collision, _obj_text(mesh.parts, separate=True))
    return visual, collision


# ---------------------------------------------------------------- watertight meshes

def _ear_clip(poly: np.ndarray) -> list[tuple[int, int, int]]:
    """Triangulate a simple counter-clockwise polygon (n, 2) by ear clipping."""
    idx = list(range(len(poly)))
    tris = []

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    def inside(p, a, b, c):
        return cross(a, b, p) >= -1e-12 and cross(b, c, p) >= -1e-12 and cross(c, a, p) >= -1e-12

    guard = 0
    while len(idx) > 3 and guard < 10000:
        guard += 1
        for k in range(len(idx)):
            i0, i1, i2 = idx[k - 1], idx[k], idx[(k + 1) % len(idx)]
            a, b, c = poly[i0], poly[i1], poly[i2]
            if cross(a, b, c) <= 1e-12:
                continue
            if any(inside(poly[m], a, b, c) for m in idx if m not in (i0, i1, i2)):
                continue
            tris.append((i0, i1, i2))
            idx.pop(k)
            break
    tris.append(tuple(idx))
    return tris


def block_profile(shape: str, size, segments: int = 24) -> tuple[np.ndarray, str, float]:
    """(outline polygon, extrusion axis, depth) of a block: its exact outer surface."""
    sx, sy, sz = size
    if shape in ("cube", "cuboid"):
        return _rect(sx, sz), "y", sy
    if shape == "cylinder":
        t = np.linspace(0, 2 * math.pi, segments, endpoint=False)
        return np.column_stack([sx / 2 * np.cos(t), sy / 2 * np.sin(t)]), "z", sz
    if shape == "half_cylinder":
        t = np.linspace(0, math.pi, segments // 2 + 1)
        return np.column_stack([sx / 2 * np.cos(t), -sz / 2 + sz * np.sin(t)]), "y", sy
    if shape == "triangle":
        return np.array([[-sx / 2, -sz / 2], [sx / 2, -sz / 2], [0.0, sz / 2]]), "y", sy
    width, height = arch_opening(size)
    r = width / 2
    bottom, top = -sz / 2, sz / 2
    t = np.linspace(math.pi, 0.0, max(4, segments // 3) + 1)
    arc = np.column_stack([r * np.cos(t), bottom + height - r + r * np.sin(t)])
    poly = np.concatenate([[[-sx / 2, bottom], [-r, bottom]], arc, [[r, bottom], [sx / 2, bottom],
                                                                     [sx / 2, top], [-sx / 2, top]]])
    return poly, "y", sy


def watertight_obj(shape: str, size=None) -> str:
    """OBJ text of a block as one closed surface (as mesh files from other block sets are)."""
    size = size or DEFAULT_SIZES[shape]
    poly, axis, depth = block_profile(shape, size)
    n = len(poly)
    lo, hi = -depth / 2, depth / 2
    if axis == "y":
        verts = [(x, lo, z) for x, z in poly] + [(x, hi, z) for x, z in poly]
    else:
        verts = [(x, y, lo) for x, y in poly] + [(x, y, hi) for x, y in poly]
    faces = []
    for a, b, c in _ear_clip(poly):
        faces += [(a, c, b), (a + n, b + n, c + n)]
    for k in range(n):
        k2 = (k + 1) % n
        faces += [(k, k2, k2 + n), (k, k2 + n, k + n)]
    verts = np.array(verts)
    # orient by the sign of the enclosed volume
    tri = verts[np.array(faces)]
    vol = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum()
    if vol < 0:
        faces = [(a, c, b) for a, b, c in faces]
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in verts]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    return "\n".join(lines) + "\n"
