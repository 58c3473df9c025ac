"""Spawning scene objects (blocks, meshes, URDFs) into a pybullet client."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from iosg_cli.errors import SimulationError
from iosg_cli.scene.schema import ObjectSpec
from iosg_cli.sim.meshes import prepare_mesh
from iosg_cli.sim.shapes import block_files, make_block
from iosg_cli.sim.textures import texture_file

DENSITY = 700.0        # kg / m^3 (wood-like blocks)
DEFAULT_FRICTION = 0.8
# Bullet pads convex hulls by a collision margin (about 1 mm by default), so cubes placed face to face
# start 2 mm into each other and stacked objects rest 2 mm apart. 0.5 mm halves that
# (``settle.separate`` resolves the rest). With no margin Bullet's ray tests miss convex hulls; smaller
# margins made the heuristic's pushes uncover hidden targets less often (first pushes of 80 exploration
# trials: 34 % at 0.1 mm, 39 % at 0.25 mm, 47 % at 0.5 mm as with the default).
COLLISION_MARGIN = 0.0005


@dataclass
class SimObject:
    """An object in the simulator and what is known about it."""

    body: int
    name: str
    is_target: bool
    color: tuple[float, float, float] | None
    local_points: np.ndarray        # points on the collision geometry, body frame
    half_height: float              # lowest point below the body origin (for resting on the table)
    spec: ObjectSpec | None = None
    meta: dict = field(default_factory=dict)


def euler_to_quaternion(client, rpy) -> tuple[float, float, float, float]:
    return tuple(client.getQuaternionFromEuler(rpy))


def spawn(client, spec: ObjectSpec, cache_dir: Path, position=None, orientation=None) -> SimObject:
    """Create ``spec`` in the client at its pose (or the given one)."""
    pos = tuple(position if position is not None else spec.position)
    if orientation is not None:
        quat = tuple(orientation)
    elif spec.quaternion is not None:
        quat = tuple(spec.quaternion)
    else:
        quat = euler_to_quaternion(client, spec.orientation)
    if spec.shape:
        obj = _spawn_block(client, spec, cache_dir, pos, quat)
    elif spec.mesh:
        obj = _spawn_mesh(client, spec, cache_dir, pos, quat)
    else:
        obj = _spawn_urdf(client, spec, pos, quat)
    friction = spec.friction if spec.friction is not None else DEFAULT_FRICTION
    for link in range(-1, client.getNumJoints(obj.body)):
        client.changeDynamics(obj.body, link, lateralFriction=friction, spinningFriction=0.001,
                              rollingFriction=0.0001, restitution=0.0, collisionMargin=COLLISION_MARGIN)
    if spec.texture is not None:
        tex = client.loadTexture(str(texture_file(spec.texture, cache_dir)))
        for link in range(-1, client.getNumJoints(obj.body)):
            client.changeVisualShape(obj.body, link, textureUniqueId=tex, rgbaColor=[1, 1, 1, 1])
    elif spec.color is not None:       # a colour paints the object plain: a URDF's own textures are removed
        for link in range(-1, client.getNumJoints(obj.body)):
            client.changeVisualShape(obj.body, link, textureUniqueId=-1, rgbaColor=[*spec.color, 1.0])
    return obj


def _spawn_block(client, spec, cache_dir, pos, quat) -> SimObject:
    size = tuple(s * spec.scale for s in (spec.size or make_block(spec.shape).size))
    mesh = make_block(spec.shape, size)
    visual_file, collision_file = block_files(mesh, cache_dir)
    col = client.createCollisionShape(client.GEOM_MESH, fileName=str(collision_file))
    vis = client.createVisualShape(client.GEOM_MESH, fileName=str(visual_file),
                                   rgbaColor=[*(spec.color or (0.72, 0.7, 0.66)), 1.0])
    mass = spec.mass if spec.mass is not None else DENSITY * mesh.volume()
    body = client.createMultiBody(baseMass=mass, baseCollisionShapeIndex=col, baseVisualShapeIndex=vis,
                                  basePosition=pos, baseOrientation=quat)
    pts = mesh.vertices
    return SimObject(body, spec.name, spec.target, spec.color, pts, _half_height(client, pts, quat), spec,
                     {"kind": "shape", "shape": spec.shape, "size": list(size)})


def _spawn_mesh(client, spec, cache_dir, pos, quat) -> SimObject:
    prepared = prepare_mesh(spec.mesh, spec.scale, cache_dir)
    col = client.createCollisionShape(client.GEOM_MESH, fileName=str(prepared.collision))
    vis = client.createVisualShape(client.GEOM_MESH, fileName=str(prepared.visual),
                                   rgbaColor=[*(spec.color or (0.72, 0.7, 0.66)), 1.0])
    if col < 0 or vis < 0:
        raise SimulationError("pybullet could not load the mesh", source=spec.mesh, fix="check the mesh file")
    mass = spec.mass if spec.mass is not None else max(0.01, DENSITY * prepared.volume)
    body = client.createMultiBody(baseMass=mass, baseCollisionShapeIndex=col, baseVisualShapeIndex=vis,
                                  basePosition=pos, baseOrientation=quat)
    pts = prepared.vertices
    return SimObject(body, spec.name, spec.target, spec.color, pts, _half_height(client, pts, quat), spec,
                     {"kind": "mesh", "mesh": spec.mesh, "convex": prepared.convex})


def _spawn_urdf(client, spec, pos, quat) -> SimObject:
    try:
        body = client.loadURDF(spec.urdf, basePosition=pos, baseOrientation=quat, globalScaling=spec.scale)
    except Exception as exc:  # pybullet raises a bare error
        raise SimulationError(f"pybullet could not load the URDF ({exc})", source=spec.urdf,
                              fix="check the URDF and the mesh files it names") from None
    if spec.mass is not None:
        client.changeDynamics(body, -1, mass=spec.mass)
    pts = urdf_points(client, body)
    return SimObject(body, spec.name, spec.target, spec.color, pts, _half_height(client, pts, quat), spec,
                     {"kind": "urdf", "urdf": spec.urdf})


def _half_height(client, pts: np.ndarray, quat) -> float:
    rot = np.array(client.getMatrixFromQuaternion(quat)).reshape(3, 3)
    return float(-(pts @ rot.T)[:, 2].min()) if len(pts) else 0.02


def urdf_points(client, body: int) -> np.ndarray:
    """Points on a loaded body's collision shapes, in the base frame (base link only for articulated)."""
    pts = []
    for shape in client.getCollisionShapeData(body, -1):
        geom, dims, filename = shape[2], shape[3], shape[4]
        local_pos, local_orn = np.array(shape[5]), shape[6]
        rot = np.array(client.getMatrixFromQuaternion(local_orn)).reshape(3, 3)
        if geom == client.GEOM_BOX:
            hx, hy, hz = (d / 2 for d in dims)
            cand = np.array([[sx * hx, sy * hy, sz * hz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        elif geom in (client.GEOM_CYLINDER, client.GEOM_CAPSULE):
            length, radius = dims[0], dims[1]
            t = np.linspace(0, 2 * math.pi, 16, endpoint=False)
            ring = np.column_stack([radius * np.cos(t), radius * np.sin(t)])
            cand = np.concatenate([np.column_stack([ring, np.full(16, z)]) for z in (-length / 2, length / 2)])
        elif geom == client.GEOM_SPHERE:
            r = dims[0]
            cand = np.array([[r * a, r * b, r * c] for a, b, c in
                             [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)]])
        elif geom == client.GEOM_MESH and filename:
            name = filename.decode() if isinstance(filename, bytes) else filename
            try:
                import trimesh

                cand = np.asarray(trimesh.load(name, force="mesh", skip_materials=True).vertices) * np.array(dims)
            except Exception:
                lo, hi = client.getAABB(body, -1)
                cand = np.array([lo, hi]) - np.array(client.getBasePositionAndOrientation(body)[0])
        else:
            continue
        pts.append(cand @ rot.T + local_pos)
    if not pts:
        lo, hi = client.getAABB(body, -1)
        centre = np.array(client.getBasePositionAndOrientation(body)[0])
        return np.array([lo, hi]) - centre
    return np.concatenate(pts)
