import math

import numpy as np
import pybullet as pb
import pytest

from iosg_cli.errors import SceneError
from iosg_cli.scene.gti_export import quaternion_to_euler_xyz
from iosg_cli.scene.gti_import import euler_xyz_to_quaternion, gti_scene, parse_gti_case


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
    (meshes / "0.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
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
