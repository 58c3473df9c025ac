"""Recovering each mesh file's shape frame from a saved case (GTI / VPG imports).

A case of the prior work stores the pose of its simulator's *shape frame*:
world vertices = R * P * v + t, where v are the file's (bounding-box-centred)
vertices and P, one of the 24 axis-aligned rotations, differs from mesh file
to mesh file. The saved cases were at rest, so the right P is the one under
which every object rests on the table or on another object, stands stably and
interpenetrates nothing. This module scores that consistency with the real
collision geometry (pybullet closest points, no stepping) and chooses P per
mesh jointly over all objects of all cases by coordinate descent.

Rotation syntax: ``x,-z,y`` gives the shape frame's x, y and z coordinates in
terms of the file's, i.e. v' = (v_x, -v_z, v_y); ``identity`` is ``x,y,z``.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from iosg_cli.errors import IosgError

AXES = "xyz"


@dataclass(frozen=True)
class AxisRotation:
    """A proper rotation that maps coordinate axes onto coordinate axes (a signed permutation)."""

    rows: tuple[tuple[int, int, int], ...]

    @property
    def matrix(self) -> np.ndarray:
        return np.array(self.rows, dtype=float)

    @property
    def name(self) -> str:
        if self.is_identity:
            return "identity"
        parts = []
        for row in self.rows:
            k = next(i for i, c in enumerate(row) if c)
            parts.append(("-" if row[k] < 0 else "") + AXES[k])
        return ",".join(parts)

    @property
    def is_identity(self) -> bool:
        return self.rows == ((1, 0, 0), (0, 1, 0), (0, 0, 1))

    @property
    def angle(self) -> float:
        """Rotation angle in radians (0 for the identity, pi for half turns)."""
        return math.acos(max(-1.0, min(1.0, (float(np.trace(self.matrix)) - 1.0) / 2.0)))


@lru_cache(maxsize=1)
def axis_rotations() -> tuple[AxisRotation, ...]:
    """The 24 axis-aligned rotations, identity first, then by angle (a fixed, deterministic order)."""
    found = []
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1, -1), repeat=3):
            rows = tuple(tuple(signs[r] if c == perm[r] else 0 for c in range(3)) for r in range(3))
            if round(np.linalg.det(np.array(rows, dtype=float))) == 1:
                found.append(AxisRotation(rows))
    found.sort(key=lambda rot: (round(rot.angle, 6), rot.name))
    return tuple(found)


ROTATION_HELP = ("a signed axis permutation giving the shape frame's x,y,z in file axes, e.g. 'x,-z,y' "
                 "(v' = (v_x, -v_z, v_y)), or 'identity'")


def parse_rotation(text: str, source: str = "--mesh-frame") -> AxisRotation:
    """``identity`` or ``a,b,c`` with each of a, b, c one of x, y, z with an optional sign."""
    raw = text.strip().lower().replace(" ", "")
    if raw in ("identity", "id", "x,y,z", "+x,+y,+z"):
        return axis_rotations()[0]
    parts = raw.split(",")
    rows = []
    for part in parts:
        sign = -1 if part.startswith("-") else 1
        axis = part.lstrip("+-")
        if len(part) - len(axis) > 1 or axis not in tuple(AXES):   # one axis name, not a substring of "xyz"
            rows = None
            break
        row = [0, 0, 0]
        row[AXES.index(axis)] = sign
        rows.append(tuple(row))
    if rows is None or len(rows) != 3 or len({next(i for i, c in enumerate(r) if c) for r in rows}) != 3:
        raise IosgError(f"bad rotation {text!r}", source=source, fix=f"write {ROTATION_HELP}")
    rot = AxisRotation(tuple(rows))
    if round(np.linalg.det(rot.matrix)) != 1:
        raise IosgError(f"rotation {text!r} is a mirror image, not a rotation", source=source,
                        fix="flip the sign of one more axis, or swap two axes (e.g. 'y,x,-z')")
    return rot


def matrix_to_quaternion(m: np.ndarray) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of a rotation matrix."""
    m = np.asarray(m, dtype=float)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = ((m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s)
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = (0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s)
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = ((m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = ((m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s)
    norm = math.sqrt(sum(c * c for c in q))
    return tuple(float(c / norm) for c in q)  # type: ignore[return-value]


# ---------------------------------------------------------------- inputs and results

@dataclass
class MeshShape:
    """A mesh file as the loader prepares it: normalised, bounding-box-centred vertices and collision parts."""

    key: str                  # resolved file path (with scale): one P per key
    label: str                # the name the cases use
    vertices: np.ndarray      # (n, 3)
    collision: Path
    centre_of_mass: np.ndarray

    @property
    def radius(self) -> float:
        return float(np.linalg.norm(self.vertices, axis=1).max())


@dataclass
class PlacedObject:
    """One object line of a case: the mesh and the pose of its shape frame."""

    case: str
    name: str
    mesh: str                 # MeshShape.key
    position: np.ndarray      # (3,) world
    rotation: np.ndarray      # (3, 3) R of the case


@dataclass(frozen=True)
class FrameConfig:
    table_tolerance: float = 0.004        # lowest point this close to the table rests on it
    support_tolerance: float = 0.004      # gap to a supporting object
    support_normal: float = 0.7           # a support contact's normal is this vertical (|n_z|): not a side touch
    penetration_tolerance: float = 0.003  # interpenetration allowed (other simulators' margins)
    stability_margin: float = 0.003       # centre of mass inside the footprint on the table by this much
    query_distance: float = 0.02          # farthest contact gap measured
    max_rounds: int = 6
    raw_weight: float = 0.1               # weight of the untoleranced amounts (breaks near-ties)
    tie: float = 5e-5                     # score differences below this (0.5 mm of raw amount) are noise:
                                          # the earlier rotation in order (identity first) is kept
    ambiguity: float = 2e-4               # alternatives scoring within this of the best are reported


@dataclass
class Inconsistency:
    case: str
    kind: str                 # floating | below_table | interpenetrating | unstable
    objects: tuple[str, ...]
    amount: float             # metres (gap, depth), or the centre of mass's distance outside the footprint

    def describe(self) -> str:
        mm = 1000 * self.amount
        if self.kind == "interpenetrating":
            return f"{self.objects[0]} and {self.objects[1]} interpenetrate by {mm:.1f} mm"
        if self.kind == "below_table":
            return f"{self.objects[0]} reaches {mm:.1f} mm into the table"
        if self.kind == "floating":
            return f"{self.objects[0]} floats {mm:.1f} mm above its support"
        return f"{self.objects[0]} rests on an edge (centre of mass {mm:.1f} mm from inside its footprint)"

    def to_dict(self) -> dict:
        return {"case": self.case, "kind": self.kind, "objects": list(self.objects), "mm": round(1000 * self.amount, 2)}


@dataclass
class FrameChoice:
    label: str
    rotation: AxisRotation
    how: str                                  # recovered | given | as-is
    objects: int
    alternatives: tuple[AxisRotation, ...] = ()   # other rotations (not symmetries) that fit as well

    def to_dict(self) -> dict:
        return {"mesh": self.label, "rotation": self.rotation.name, "how": self.how, "objects": self.objects,
                "also_fits": [a.name for a in self.alternatives]}


@dataclass
class FrameResult:
    choices: dict[str, FrameChoice] = field(default_factory=dict)    # by MeshShape.key
    inconsistencies: list[Inconsistency] = field(default_factory=list)
    score: float = 0.0
    rounds: int = 0

    def rotation(self, key: str) -> AxisRotation:
        return self.choices[key].rotation


# ---------------------------------------------------------------- geometry helpers

def _hull_2d(points: np.ndarray) -> np.ndarray:
    """Convex hull (counter-clockwise) of 2D points by the monotone chain."""
    pts = np.unique(np.round(points, 9), axis=0)
    if len(pts) <= 2:
        return pts
    pts = pts[np.lexsort((pts[:, 1], pts[:, 0]))]

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 1e-12:
            lower.pop()
        lower.append(p)
    for p in pts[::-1]:
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 1e-12:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    t = 0.0 if not ab.any() else float(np.clip(np.dot(p - a, ab) / np.dot(ab, ab), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + t * ab)))


def inside_distance(point: np.ndarray, hull: np.ndarray) -> float:
    """Signed distance of a 2D point from a convex polygon's boundary (positive inside)."""
    if len(hull) == 1:
        return -float(np.linalg.norm(point - hull[0]))
    edges = [(hull[k], hull[(k + 1) % len(hull)]) for k in range(len(hull))]
    dist = min(_segment_distance(point, a, b) for a, b in edges)
    if len(hull) < 3:
        return -dist
    inside = all((b[0] - a[0]) * (point[1] - a[1]) - (b[1] - a[1]) * (point[0] - a[0]) >= 0 for a, b in edges)
    return dist if inside else -dist


def same_geometry(vertices: np.ndarray, a: np.ndarray, b: np.ndarray, tol: float = 5e-4) -> bool:
    """True when rotations ``a`` and ``b`` map the vertex set onto the same set (a symmetry of the mesh)."""
    from scipy.spatial import cKDTree

    pa, pb_ = vertices @ a.T, vertices @ b.T
    da, _ = cKDTree(pb_).query(pa)
    if da.max() > tol:
        return False
    db, _ = cKDTree(pa).query(pb_)
    return bool(db.max() <= tol)


def distinct_rotations(vertices: np.ndarray) -> list[int]:
    """Indices into ``axis_rotations()`` of one rotation per distinct placement of the mesh (first in order).

    Rotations A and B place the mesh alike when A^T B is one of its symmetries (a cube has one placement,
    a box of three different sides six).
    """
    rots = axis_rotations()
    eye = np.eye(3)
    symmetries = [r.matrix for r in rots if same_geometry(vertices, r.matrix, eye)]
    chosen: list[int] = []
    for k, rot in enumerate(rots):
        if not any(any(np.allclose(rots[c].matrix.T @ rot.matrix, sym) for sym in symmetries) for c in chosen):
            chosen.append(k)
    return chosen


# ---------------------------------------------------------------- the consistency model

class _Model:
    """Per-object and per-pair terms of the consistency score, computed lazily and cached."""

    def __init__(self, meshes: dict[str, MeshShape], objects: list[PlacedObject], config: FrameConfig):
        from iosg_cli.sim.client import direct_client

        self.meshes, self.objects, self.cfg = meshes, objects, config
        self.rots = axis_rotations()
        self.p = direct_client()
        self.offset = self._margin_offset()
        shapes = {key: self.p.createCollisionShape(self.p.GEOM_MESH, fileName=str(m.collision))
                  for key, m in meshes.items()}
        for key, shape in shapes.items():
            if shape < 0:
                raise IosgError("pybullet could not load the mesh's collision shape", source=meshes[key].label,
                                fix="check the mesh file")
        self.bodies = [self.p.createMultiBody(0, shapes[o.mesh], -1, o.position.tolist()) for o in objects]
        self.posed: list[int | None] = [None] * len(objects)
        self.neighbours: list[list[int]] = [[] for _ in objects]
        for i, j in itertools.combinations(range(len(objects)), 2):
            a, b = objects[i], objects[j]
            reach = meshes[a.mesh].radius + meshes[b.mesh].radius + config.query_distance
            if a.case == b.case and np.linalg.norm(a.position - b.position) <= reach:
                self.neighbours[i].append(j)
                self.neighbours[j].append(i)
        self._single: dict[tuple[int, int], tuple] = {}
        self._pair: dict[tuple[int, int, int, int], tuple] = {}

    def close(self) -> None:
        try:
            self.p.disconnect()
        except Exception:  # already gone
            pass

    def _margin_offset(self) -> float:
        """What pybullet's collision margins take off a measured distance (two boxes 1 cm apart)."""
        corners = [[x, y, z] for x in (-0.02, 0.02) for y in (-0.02, 0.02) for z in (-0.02, 0.02)]
        shape = self.p.createCollisionShape(self.p.GEOM_MESH, vertices=corners)
        a = self.p.createMultiBody(0, shape, -1, [0, 0, 5])
        b = self.p.createMultiBody(0, shape, -1, [0.05, 0, 5])
        pts = self.p.getClosestPoints(a, b, 0.05)
        self.p.removeBody(a)
        self.p.removeBody(b)
        return 0.01 - min(pt[8] for pt in pts) if pts else 0.0

    # one object under a rotation: lowest / highest point, footprint stability
    def single(self, i: int, r: int) -> tuple[float, float, float]:
        key = (i, r)
        if key not in self._single:
            obj, mesh = self.objects[i], self.meshes[self.objects[i].mesh]
            rot = obj.rotation @ self.rots[r].matrix
            world = mesh.vertices @ rot.T + obj.position
            zmin, zmax = float(world[:, 2].min()), float(world[:, 2].max())
            instability = 0.0
            if abs(zmin) <= self.cfg.table_tolerance:
                foot = world[world[:, 2] <= zmin + 0.002][:, :2]
                com = (rot @ mesh.centre_of_mass + obj.position)[:2]
                instability = max(0.0, self.cfg.stability_margin - inside_distance(com, _hull_2d(foot)))
            self._single[key] = (zmin, zmax, instability)
        return self._single[key]

    def _pose(self, i: int, r: int) -> None:
        if self.posed[i] != r:
            obj = self.objects[i]
            quat = matrix_to_quaternion(obj.rotation @ self.rots[r].matrix)
            self.p.resetBasePositionAndOrientation(self.bodies[i], obj.position.tolist(), quat)
            self.posed[i] = r

    # a pair under rotations: distance (negative: penetration) and the gaps of the mostly vertical contacts under
    # each one's middle (a neighbour touched at the side in the lower half does not hold an object up)
    def pair(self, i: int, j: int, ri: int, rj: int) -> tuple[float, float, float]:
        if i > j:
            d, gj, gi = self.pair(j, i, rj, ri)
            return d, gi, gj
        key = (i, j, ri, rj)
        if key not in self._pair:
            self._pose(i, ri)
            self._pose(j, rj)
            zi, zj = self.single(i, ri), self.single(j, rj)
            mid_i, mid_j = 0.5 * (zi[0] + zi[1]), 0.5 * (zj[0] + zj[1])
            d = gi = gj = math.inf
            for pt in self.p.getClosestPoints(self.bodies[i], self.bodies[j], self.cfg.query_distance):
                dist = pt[8] + self.offset
                d = min(d, dist)
                if abs(pt[7][2]) <= self.cfg.support_normal:
                    continue
                if pt[5][2] <= mid_i:
                    gi = min(gi, max(dist, 0.0))
                if pt[6][2] <= mid_j:
                    gj = min(gj, max(dist, 0.0))
            self._pair[key] = (d, gi, gj)
        return self._pair[key]

    # the score terms
    def object_terms(self, i: int, assign: list[int]) -> tuple[float, float]:
        """(excess over the tolerances, raw amount) of object i resting badly."""
        cfg = self.cfg
        zmin, _, instability = self.single(i, assign[i])
        support = min((self.pair(i, j, assign[i], assign[j])[1] for j in self.neighbours[i]), default=math.inf)
        below = max(0.0, -zmin)
        gap = 0.0 if zmin <= cfg.table_tolerance else min(zmin, support)
        unstable = instability if support > cfg.support_tolerance else 0.0
        excess = max(0.0, below - cfg.table_tolerance) + max(0.0, gap - cfg.support_tolerance) + unstable
        return excess, below + gap + unstable

    def pair_terms(self, i: int, j: int, assign: list[int]) -> tuple[float, float]:
        depth = max(0.0, -self.pair(i, j, assign[i], assign[j])[0])
        return max(0.0, depth - self.cfg.penetration_tolerance), depth

    def local_score(self, members: list[int], assign: list[int]) -> float:
        """The part of the total score that depends on the rotations of ``members``."""
        touched = set(members)
        for i in members:
            touched.update(self.neighbours[i])
        excess = raw = 0.0
        for i in sorted(touched):
            e, r = self.object_terms(i, assign)
            excess, raw = excess + e, raw + r
        seen = set()
        for i in members:
            for j in self.neighbours[i]:
                key = (min(i, j), max(i, j))
                if key not in seen:
                    seen.add(key)
                    e, r = self.pair_terms(i, j, assign)
                    excess, raw = excess + e, raw + r
        return excess + self.cfg.raw_weight * raw

    def total_score(self, assign: list[int]) -> float:
        return self.local_score(list(range(len(self.objects))), assign)

    def inconsistencies(self, assign: list[int]) -> list[Inconsistency]:
        cfg, found = self.cfg, []
        for i, obj in enumerate(self.objects):
            zmin, _, instability = self.single(i, assign[i])
            support = min((self.pair(i, j, assign[i], assign[j])[1] for j in self.neighbours[i]), default=math.inf)
            if -zmin > cfg.table_tolerance:
                found.append(Inconsistency(obj.case, "below_table", (obj.name,), -zmin))
            elif zmin > cfg.table_tolerance and min(zmin, support) > cfg.support_tolerance:
                found.append(Inconsistency(obj.case, "floating", (obj.name,), min(zmin, support)))
            elif instability > 0 and support > cfg.support_tolerance:
                found.append(Inconsistency(obj.case, "unstable", (obj.name,), instability))
            for j in self.neighbours[i]:
                if j > i:
                    depth = -self.pair(i, j, assign[i], assign[j])[0]
                    if depth > cfg.penetration_tolerance:
                        found.append(Inconsistency(obj.case, "interpenetrating", (obj.name, self.objects[j].name), depth))
        return found


def recover_frames(meshes: dict[str, MeshShape], objects: list[PlacedObject],
                   given: dict[str, AxisRotation] | None = None, recover: bool = True,
                   config: FrameConfig | None = None) -> FrameResult:
    """Choose one axis rotation per mesh (``given`` ones fixed; identity for the rest when not ``recover``)."""
    config = config or FrameConfig()
    given = dict(given or {})
    rots = axis_rotations()
    index = {rot: k for k, rot in enumerate(rots)}
    start = {key: index[given[key]] if key in given else 0 for key in meshes}
    members = {key: [i for i, o in enumerate(objects) if o.mesh == key] for key in meshes}
    free = sorted((key for key in meshes if recover and key not in given and members[key]),
                  key=lambda k: meshes[k].label)
    candidates = {key: distinct_rotations(meshes[key].vertices) for key in free}
    model = _Model(meshes, objects, config)
    try:
        assign = [start[o.mesh] for o in objects]
        current = dict(start)
        rounds = 0

        def score_with(key, r):
            for i in members[key]:
                assign[i] = r
            return model.local_score(members[key], assign)

        for rounds in range(1, config.max_rounds + 1):
            changed = False
            for key in free:
                best, best_score = current[key], score_with(key, current[key])
                for r in candidates[key]:
                    if r != current[key]:
                        s = score_with(key, r)
                        if s < best_score - config.tie:
                            best, best_score = r, s
                score_with(key, best)
                if best != current[key]:
                    current[key], changed = best, True
            if not changed:
                break
        result = FrameResult(rounds=rounds)
        for key, mesh in meshes.items():
            how = "given" if key in given else ("recovered" if recover else "as-is")
            alternatives: list[AxisRotation] = []
            if key in free:
                chosen = current[key]
                best_score = score_with(key, chosen)
                alternatives = [rots[r] for r in candidates[key]
                                if r != chosen and score_with(key, r) <= best_score + config.ambiguity]
                score_with(key, chosen)
            result.choices[key] = FrameChoice(mesh.label, rots[current[key]], how, len(members[key]),
                                              tuple(alternatives))
        result.score = model.total_score(assign)
        result.inconsistencies = model.inconsistencies(assign)
        return result
    finally:
        model.close()


def load_mesh_shape(path: str | Path, label: str, scale: float = 1.0) -> MeshShape:
    """A mesh file prepared exactly as the scene loader will prepare it (units, scale, re-centring)."""
    import trimesh

    from iosg_cli.sim.meshes import prepare_mesh

    try:
        prepared = prepare_mesh(path, scale)
    except IosgError:
        raise
    except Exception as exc:  # trimesh / qhull fail on flat or degenerate meshes with many types
        raise IosgError(f"cannot use the mesh ({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})",
                        source=str(path), fix="give a closed mesh with volume (not flat, at least 4 vertices)") from None
    com = np.zeros(3)
    try:
        visual = trimesh.load(str(prepared.visual), force="mesh", process=True, skip_materials=True)
        if visual.is_watertight and visual.volume > 0:
            com = np.asarray(visual.center_mass, dtype=float)
    except Exception:  # fall back to the bounding-box centre
        pass
    return MeshShape(key=f"{Path(path).resolve()}@{scale}", label=label, vertices=prepared.vertices,
                     collision=prepared.collision, centre_of_mass=com)
