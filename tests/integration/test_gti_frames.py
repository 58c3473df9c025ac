"""Mesh frames recovered on import: cases of the project's blocks exported with turned mesh files.

Each mesh file's vertices are written turned by an axis-aligned rotation Q
while the case keeps the blocks' poses (``export_gti_case(frame_seed=...)``),
like a simulator whose shape frame is not the file's axes. The import must
find the rotations back from the cases alone: the imported world geometry has
to match the original, and the imported scenes must settle without motion.
"""

from __future__ import annotations

import math
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pybullet as pb
import pytest
from scipy.spatial import cKDTree

from iosg_cli.scene.colors import parse_color
from iosg_cli.scene.gti_export import export_gti_case, file_rotation, settled_copy
from iosg_cli.scene.loader import load_scene
from iosg_cli.scene.mesh_frames import same_geometry
from iosg_cli.scene.schema import JitterSpec, ObjectSpec, Scene
from iosg_cli.sim.env import TabletopEnv
from iosg_cli.sim.meshes import prepare_mesh
from iosg_cli.sim.shapes import watertight_obj

FRAME_SEED = 2
TARGET = (0.024, 0.045, 0.024)
ARCH = (0.10, 0.05, 0.05)
SLAB = (0.12, 0.05, 0.012)
PILLAR = (0.03, 0.07, 0.03)
BAR = (0.08, 0.04, 0.03)
CUBE = (0.04, 0.04, 0.04)
CYLINDER = (0.04, 0.04, 0.05)


def _block(name, shape, size, xy, z, yaw=0.0, pitch=0.0, target=False) -> ObjectSpec:
    return ObjectSpec(name=name, shape=shape, size=size, color=parse_color("red" if target else "block"),
                      position=(round(float(xy[0]), 6), round(float(xy[1]), 6), z),
                      orientation=(0.0, pitch, yaw), target=target)


def generated_cases() -> list[Scene]:
    """Three saved-at-rest cases with exact contacts: structures over targets, stacks, standing blocks."""
    # an arch over the target, a slab on the arch, a stack of cubes against its side, a cylinder at its end
    c, yaw = np.array([0.42, -0.09]), 0.4
    d, n = np.array([math.cos(yaw), math.sin(yaw)]), np.array([-math.sin(yaw), math.cos(yaw)])
    arch = [
        _block("target", "cuboid", TARGET, c, 0.012, yaw, target=True),
        _block("arch", "arch", ARCH, c, 0.025, yaw),
        _block("slab", "cuboid", SLAB, c, 0.056, yaw),
        _block("cube_low", "cube", CUBE, c + 0.045 * n, 0.02, yaw),
        _block("cube_high", "cube", CUBE, c + 0.045 * n, 0.06, yaw),
        _block("cylinder", "cylinder", CYLINDER, c + 0.07 * d, 0.025),
    ]
    # a roof (the same slab) on two pillars that hold the target between them
    c, yaw = np.array([0.58, 0.10]), -0.9
    d = np.array([math.cos(yaw), math.sin(yaw)])
    roof = [
        _block("target", "cuboid", TARGET, c, 0.012, yaw, target=True),
        _block("pillar_a", "cuboid", PILLAR, c - 0.027 * d, 0.015, yaw),
        _block("pillar_b", "cuboid", PILLAR, c + 0.027 * d, 0.015, yaw),
        _block("roof", "cuboid", SLAB, c, 0.036, yaw),
    ]
    # a stack on a lying bar (cube, then a standing cylinder) and the same bar standing on its end beside it
    c, yaw = np.array([0.45, 0.12]), 1.2
    d = np.array([math.cos(yaw), math.sin(yaw)])
    stack = [
        _block("bar", "cuboid", BAR, c, 0.015, yaw),
        _block("cube", "cube", CUBE, c, 0.05, yaw + 0.3, target=True),
        _block("cylinder", "cylinder", CYLINDER, c, 0.095),
        _block("bar_up", "cuboid", BAR, c + 0.055 * d, 0.04, yaw, pitch=math.pi / 2),
    ]
    return [Scene("arch-slab", objects=arch), Scene("roof", objects=roof), Scene("stack", objects=stack)]


def iosg(*args):
    return subprocess.run([sys.executable, "-m", "iosg_cli", *args], capture_output=True, text=True)


def import_gti(*args):
    """``iosg scenes import-gti`` on cases whose names say no task, as coordination cases."""
    return iosg("scenes", "import-gti", "--task", "coordination", *args)


def _matrix(spec: ObjectSpec) -> np.ndarray:
    quat = spec.quaternion if spec.quaternion is not None else pb.getQuaternionFromEuler(spec.orientation)
    return np.array(pb.getMatrixFromQuaternion(quat)).reshape(3, 3)


def original_vertices(spec: ObjectSpec) -> np.ndarray:
    text = watertight_obj(spec.shape, spec.size)
    v = np.array([[float(x) for x in line.split()[1:4]] for line in text.splitlines() if line.startswith("v ")])
    return v @ _matrix(spec).T + np.array(spec.position)


def imported_vertices(spec: ObjectSpec) -> np.ndarray:
    return prepare_mesh(spec.mesh, spec.scale).vertices @ _matrix(spec).T + np.array(spec.position)


def mismatch(a: np.ndarray, b: np.ndarray) -> float:
    """Symmetric Hausdorff distance of two vertex sets (metres)."""
    return float(max(cKDTree(b).query(a)[0].max(), cKDTree(a).query(b)[0].max()))


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    root = tmp_path_factory.mktemp("gti-frames")
    cases = generated_cases()
    for scene in cases:
        export_gti_case(scene, root / "cases" / f"{scene.name}.txt", root / "meshes", frame_seed=FRAME_SEED)
    return root, cases


@pytest.fixture(scope="module")
def imported(exported):
    root, cases = exported
    res = import_gti(str(root / "cases"), "--mesh-dir", str(root / "meshes"),
               "--out", str(root / "scenes"), "--no-settle")
    assert res.returncode == 0, res.stderr
    return res, [load_scene(root / "scenes" / f"{scene.name}.yaml") for scene in cases]


def test_the_exported_mesh_files_are_turned(exported):
    root, _ = exported
    names = sorted(p.name for p in (root / "meshes").glob("*.obj"))
    assert len(names) == 7
    turned = []
    for name in names:
        vertices = prepare_mesh(root / "meshes" / name).vertices
        if not same_geometry(vertices, file_rotation(name, FRAME_SEED).matrix, np.eye(3)):
            turned.append(name)
    # the test only means something when the files' axes differ: all but the cube are turned for real
    assert turned == [n for n in names if not n.startswith("cube_")]


def test_recovered_frames_reproduce_the_world_geometry(imported, exported):
    res, scenes = imported
    _, cases = exported
    for original, scene in zip(cases, scenes):
        assert [o.name for o in scene.objects] == [f"{'red' if o.target else 'block'}{k}"
                                                   for k, o in enumerate(original.objects)]
        for a, b in zip(original.objects, scene.objects):
            assert mismatch(original_vertices(a), imported_vertices(b)) <= 0.002, (original.name, a.name)
    assert "consistent: every object rests" in res.stdout
    assert "recovered" in res.stdout and "cuboid_120x50x12.obj" in res.stdout


def test_as_is_import_gets_the_geometry_wrong_and_says_so(exported, tmp_path):
    root, cases = exported
    res = import_gti(str(root / "cases"), "--mesh-dir", str(root / "meshes"),
               "--out", str(tmp_path), "--no-settle", "--mesh-frame-as-is")
    assert res.returncode == 0, res.stderr
    wrong = 0
    for original in cases:
        scene = load_scene(tmp_path / f"{original.name}.yaml")
        wrong += sum(mismatch(original_vertices(a), imported_vertices(b)) > 0.01
                     for a, b in zip(original.objects, scene.objects))
    assert wrong >= 6     # of 14 (the cubes and a few turned-symmetric files come out right by chance)
    assert "as-is" in res.stdout and "still inconsistent" in res.stdout and "interpenetrate by" in res.stdout


def test_a_given_mesh_frame_overrides_the_recovery(exported, tmp_path):
    root, cases = exported
    slab = "cuboid_120x50x12.obj"
    q = file_rotation(slab, FRAME_SEED).matrix
    # the slab's right frame turned a quarter about the vertical: the slab then lies across the arch
    quarter = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1]]) @ q.T
    name = ",".join(("-" if row[np.nonzero(row)[0][0]] < 0 else "") + "xyz"[np.nonzero(row)[0][0]]
                    for row in quarter.astype(int))
    res = import_gti(str(root / "cases" / "arch-slab.txt"), "--mesh-dir", str(root / "meshes"),
               "--out", str(tmp_path / "a.yaml"), "--no-settle", "--mesh-frame", f"{slab}={name}")
    assert res.returncode == 0, res.stderr
    assert "given" in res.stdout and "block2 and block4 interpenetrate" in res.stdout
    scene = load_scene(tmp_path / "a.yaml")
    assert mismatch(original_vertices(cases[0].objects[2]), imported_vertices(scene.objects[2])) > 0.02


def test_imported_cases_settle_in_place(imported):
    _, scenes = imported
    worst = {}
    for scene in scenes:
        with TabletopEnv() as env:
            report = env.load(replace(scene, jitter=JitterSpec(0.0, 0.0)), np.random.default_rng(0), reference=False)
            assert report.valid, (scene.name, report.anomalies)
            for obj in env.objects.values():
                pos = np.array(env.pose(obj.body)[0])
                worst[(scene.name, obj.name)] = float(np.linalg.norm(pos - np.array(obj.spec.position)))
    assert len(worst) == 14
    assert max(worst.values()) <= 0.01, max(worst.items(), key=lambda kv: kv[1])


def test_settled_copy_keeps_a_resting_case_and_records_the_rest_poses():
    scene = generated_cases()[2]
    settled = settled_copy(scene)
    assert [o.name for o in settled.objects] == [o.name for o in scene.objects]
    # each resting contact keeps the two shapes' 0.5 mm collision margins apart (about 1 mm a level),
    # so the top of this case's three-level stack rests a little over 2 mm higher than placed
    for a, b in zip(scene.objects, settled.objects):
        assert b.quaternion is not None
        assert np.linalg.norm(np.array(a.position) - np.array(b.position)) < 0.003
        assert mismatch(original_vertices(a), original_vertices(b)) < 0.003
