import math

import numpy as np
import pybullet as pb
import pytest

from iosg_cli.errors import IosgError, SceneError
from iosg_cli.scene.gti_export import quaternion_to_euler_xyz
from iosg_cli.scene.gti_import import (euler_xyz_to_quaternion, find_case_files, gti_scene, output_paths,
                                        parse_gti_case)
from iosg_cli.scene.mesh_frames import axis_rotations, distinct_rotations, matrix_to_quaternion, parse_rotation
from iosg_cli.sim.shapes import watertight_obj


def rot(q):
    return np.array(pb.getMatrixFromQuaternion(q)).reshape(3, 3)


def rx(a):
    return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])


def ry(b):
    return np.array([[math.cos(b), 0, math.sin(b)], [0, 1, 0], [-math.sin(b), 0, math.cos(b)]])


def rz(c):
    return np.array([[math.cos(c), -math.sin(c), 0], [math.sin(c), math.cos(c), 0], [0, 0, 1]])


@pytest.mark.parametrize("angles", [(0.3, -0.2, 1.1), (1.5708, 0, 0), (0, 0, -2.5), (0.1, 1.2, -0.7)])
def test_euler_convention_is_rx_ry_rz(angles):
    q = euler_xyz_to_quaternion(*angles)
    assert rot(q) == pytest.approx(rx(angles[0]) @ ry(angles[1]) @ rz(angles[2]), abs=1e-9)
    back = quaternion_to_euler_xyz(q)
    assert rot(euler_xyz_to_quaternion(*back)) == pytest.approx(rot(q), abs=1e-9)


def test_parse_errors_name_the_line(tmp_path):
    case = tmp_path / "case.txt"
    case.write_text("block 0.obj -0.5 0 0.02 0 0 0\nred 1.obj -0.5 0.1 0.02 0 0\n")
    with pytest.raises(SceneError, match="8 columns") as info:
        parse_gti_case(case)
    assert info.value.field == "line 2"
    case.write_text("purple 0.obj -0.5 0 0.02 0 0 0\n")
    with pytest.raises(SceneError, match="unknown label"):
        parse_gti_case(case)
    case.write_text("red 0.obj -0.5 zero 0.02 0 0 0\n")
    with pytest.raises(SceneError, match="numbers"):
        parse_gti_case(case)


def test_target_and_mesh_checks(tmp_path):
    meshes = tmp_path / "meshes"
    meshes.mkdir()
    (meshes / "0.obj").write_text(watertight_obj("cube", (0.04, 0.04, 0.04)))
    case = tmp_path / "case.txt"
    case.write_text("red 0.obj -0.5 0 0.02 0 0 0\nblue 0.obj -0.4 0 0.02 0 0 0\n")
    with pytest.raises(SceneError, match="ambiguous"):
        gti_scene(case, meshes)
    scene = gti_scene(case, meshes, target="blue")
    assert scene.target().name == "blue1"
    assert scene.target().position == pytest.approx((0.6, 0.0, 0.02))
    case.write_text("red 9.obj -0.5 0 0.02 0 0 0\n")
    with pytest.raises(SceneError, match="not found") as info:
        gti_scene(case, meshes)
    assert info.value.field == "line 1"


def test_the_24_axis_rotations():
    rots = axis_rotations()
    assert len(rots) == 24 and len({r.rows for r in rots}) == 24
    assert rots[0].is_identity and rots[0].name == "identity"
    for r in rots:
        m = r.matrix
        assert m @ m.T == pytest.approx(np.eye(3)) and np.linalg.det(m) == pytest.approx(1.0)
        assert parse_rotation(r.name) == r
        assert rot(matrix_to_quaternion(m)) == pytest.approx(m, abs=1e-9)
    assert [r.angle for r in rots] == sorted(r.angle for r in rots)


def test_rotation_syntax():
    r = parse_rotation("x,-z,y")
    v = np.array([1.0, 2.0, 3.0])
    assert r.matrix @ v == pytest.approx([1.0, -3.0, 2.0])     # v' = (v_x, -v_z, v_y)
    assert parse_rotation(" +X, -Z, +Y ") == r and parse_rotation("identity").is_identity
    for bad, message in (("x,y,-z", "mirror"), ("x,x,y", "bad rotation"), ("x,y", "bad rotation"),
                         ("a,b,c", "bad rotation"), ("--x,y,z", "bad rotation")):
        with pytest.raises(IosgError, match=message) as info:
            parse_rotation(bad)
        assert info.value.source == "--mesh-frame" and info.value.fix


def test_random_rotation_to_quaternion():
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        m = rot(q)
        assert rot(matrix_to_quaternion(m)) == pytest.approx(m, abs=1e-9)


def test_vpg_variant(tmp_path):
    meshes = tmp_path / "meshes"
    meshes.mkdir()
    (meshes / "4.obj").write_text(watertight_obj("cube", (0.04, 0.04, 0.04)))
    case = tmp_path / "vpg.txt"
    case.write_text("4.obj 0.30 0.47 0.65 -0.5 0.0 0.02 0 0 0\n"
                    "4.obj 0.35 0.71 0.55 -0.4 0.1 0.02 0 0 0.5\n")
    parsed = parse_gti_case(case)
    assert parsed.format == "vpg" and [o.mesh for o in parsed.objects] == ["4.obj", "4.obj"]
    assert parsed.objects[1].color == pytest.approx((0.35, 0.71, 0.55))
    assert parsed.objects[1].position == pytest.approx((-0.4, 0.1, 0.02))
    with pytest.raises(SceneError, match="does not mark its target") as info:
        gti_scene(case, meshes)
    assert "line number" in info.value.fix
    with pytest.raises(SceneError, match="not a line number"):
        gti_scene(case, meshes, target="red")
    scene = gti_scene(case, meshes, target="2")
    assert [o.name for o in scene.objects] == ["object0", "object1"]
    assert scene.target().name == "object1" and scene.target().color == pytest.approx((0.35, 0.71, 0.55))
    assert scene.target().position == pytest.approx((0.6, 0.1, 0.02))
    assert rot(scene.target().quaternion) == pytest.approx(rz(0.5), abs=1e-6)
    case.write_text("4.obj 30 120 200 -0.5 0.0 0.02 0 0 0\n")
    with pytest.raises(SceneError, match="outside 0-1") as info:
        parse_gti_case(case)
    assert info.value.field == "line 1" and "255" in info.value.fix
    case.write_text("4.obj 0.3 0.4 0.6 -0.5 0.0 0.02 0 0 0\nred 4.obj -0.4 0.1 0.02 0 0 0\n")
    with pytest.raises(SceneError, match="10 columns") as info:
        parse_gti_case(case)
    assert info.value.field == "line 2"


@pytest.mark.parametrize("shape, size, placements", [
    ("cube", (0.04, 0.04, 0.04), 1),
    ("cuboid", (0.08, 0.04, 0.03), 6),          # which side is up, and which of the other two lies along x
    ("cuboid", (0.024, 0.045, 0.024), 3),       # two equal sides
    ("cylinder", (0.04, 0.04, 0.05), 3),        # standing, or lying along x or y
    ("arch", (0.10, 0.05, 0.05), 12),           # no half turn about x or y keeps an arch
])
def test_distinct_placements_of_a_mesh(shape, size, placements):
    text = watertight_obj(shape, size)
    v = np.array([[float(x) for x in line.split()[1:4]] for line in text.splitlines() if line.startswith("v ")])
    v -= (v.min(axis=0) + v.max(axis=0)) / 2
    found = distinct_rotations(v)
    assert len(found) == placements and found[0] == 0


def test_case_files_and_output_paths(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    for name in ("a/one.txt", "a/two.txt", "b/one.txt"):
        (tmp_path / name).write_text("red 0.obj -0.5 0 0.02 0 0 0\n")
    files = find_case_files([tmp_path / "a", tmp_path / "a" / "two.txt"])
    assert [f.name for f in files] == ["one.txt", "two.txt"]
    assert output_paths(files[:1], tmp_path / "s.yaml") == [tmp_path / "s.yaml"]
    assert output_paths(files, tmp_path / "out") == [tmp_path / "out" / "one.yaml", tmp_path / "out" / "two.yaml"]
    assert output_paths(files[:1], tmp_path / "a") == [tmp_path / "a" / "one.yaml"]     # an existing folder
    (tmp_path / "s.yaml").write_text("")
    with pytest.raises(IosgError, match="need a folder"):
        output_paths(files, tmp_path / "s.yaml")
    with pytest.raises(IosgError, match="both be written"):
        output_paths(find_case_files([tmp_path / "a", tmp_path / "b"]), tmp_path / "out")
    (tmp_path / "empty").mkdir()
    with pytest.raises(IosgError, match="no .txt test case"):
        find_case_files([tmp_path / "empty"])
