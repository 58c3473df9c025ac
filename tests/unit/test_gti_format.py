import math
import subprocess
import sys

import numpy as np
import pybullet as pb
import pytest

from iosg_cli.errors import IosgError, SceneError
from iosg_cli.scene.gti_export import export_gti_case, quaternion_to_euler_xyz
from iosg_cli.scene.gti_import import (ImportOptions, case_tasks, euler_xyz_to_quaternion, find_case_files,
                                        gti_scene, import_gti_cases, output_paths, parse_gti_case, task_from_name,
                                        write_scene_files)
from iosg_cli.scene.schema import ObjectSpec, Scene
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
        gti_scene(case, meshes, task="coordination")
    scene = gti_scene(case, meshes, task="coordination", target="blue")
    assert scene.target().name == "blue1"
    assert scene.target().position == pytest.approx((0.6, 0.0, 0.02))
    case.write_text("red 9.obj -0.5 0 0.02 0 0 0\n")
    with pytest.raises(SceneError, match="not found") as info:
        gti_scene(case, meshes, task="coordination")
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
                         ("a,b,c", "bad rotation"), ("--x,y,z", "bad rotation"),
                         ("xy,y,z", "bad rotation"), ("xyz,y,z", "bad rotation"), ("x,yz,z", "bad rotation"),
                         ("x,y,,z", "bad rotation"), ("x,-,z", "bad rotation")):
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
        gti_scene(case, meshes, task="coordination")
    assert "line number" in info.value.fix
    with pytest.raises(SceneError, match="not a line number"):
        gti_scene(case, meshes, task="coordination", target="red")
    scene = gti_scene(case, meshes, task="coordination", target="2")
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


@pytest.fixture
def cube_dir(mesh_folder):
    return mesh_folder("0.obj", "cube", (0.04, 0.04, 0.04))


def test_scene_errors_name_the_case_line_in_the_case_frame(tmp_path, cube_dir):
    case = tmp_path / "case.txt"
    case.write_text("block 0.obj -0.5 0 0.02 0 0 0\nred 0.obj 3.5 0 0.02 0 0 0\n")
    with pytest.raises(SceneError, match=r"x 3.5, y 0 is outside the workspace x \[-0.724, -0.276\]") as info:
        gti_scene(case, cube_dir, task="coordination")
    assert (info.value.source, info.value.field) == (str(case), "line 2") and "frame" in info.value.fix
    case.write_text("block 0.obj -0.5 0 0.02 0 0 0\n\n# a comment\nred 0.obj -0.5 0.1 -5 0 0 0\n")
    with pytest.raises(SceneError, match=r"height z = -5.0 is outside \[0, 0.4\]") as info:
        gti_scene(case, cube_dir, task="coordination")
    assert (info.value.source, info.value.field) == (str(case), "line 4")


def test_the_mesh_scale_is_checked_before_any_mesh_is_prepared(tmp_path, cube_dir):
    case = tmp_path / "case.txt"
    case.write_text("red 0.obj -0.5 0 0.02 0 0 0\n")
    # in a child process: coacd aborts the whole process (a C++ assertion) on a zero or nan scale
    code = ("import sys\nfrom iosg_cli.errors import IosgError\nfrom iosg_cli.scene.gti_import import gti_scene\n"
            "for scale in (0.0, float('nan'), float('inf'), -1.0, 5e-5, 101.0, True):\n"
            "    try:\n        gti_scene(sys.argv[1], sys.argv[2], task='coordination', mesh_scale=scale)\n"
            "    except IosgError as exc:\n        print(exc.source, '|', exc.message)\n")
    res = subprocess.run([sys.executable, "-c", code, str(case), str(cube_dir)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    assert len(lines) == 7 and all(line.startswith("--mesh-scale | ") for line in lines), res.stdout
    assert "between 0.0001 and 100" in lines[1]
    assert gti_scene(case, cube_dir, task="coordination", mesh_scale=100.0).objects[0].scale == 100.0


def test_mesh_frame_conflicts_are_errors(tmp_path):
    for folder, size in (("a", 0.04), ("b", 0.05)):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "bar.obj").write_text(watertight_obj("cuboid", (2 * size, size, 0.03)))
    case = tmp_path / "case.txt"
    case.write_text("red a/bar.obj -0.5 0 0.015 0 0 0\nblock b/bar.obj -0.4 0.1 0.015 0 0 0\n")
    with pytest.raises(IosgError, match="'bar.obj' names 2 different mesh files: a/bar.obj, b/bar.obj") as info:
        gti_scene(case, tmp_path, task="coordination", mesh_frames=("bar.obj=identity",))
    assert info.value.source == "--mesh-frame" and "with its folder" in info.value.fix
    with pytest.raises(IosgError, match="two rotations for mesh a/bar.obj: 'a/bar.obj=z,x,y' and 'a/bar.obj=id"):
        gti_scene(case, tmp_path, task="coordination", mesh_frames=("a/bar.obj=z,x,y", "a/bar.obj=identity"))
    with pytest.raises(IosgError, match="two rotations for mesh b/bar.obj"):     # one file, written two ways
        gti_scene(case, tmp_path, task="coordination", mesh_frames=("b/bar.obj=z,x,y", "./b/bar.obj=y,z,x"))
    # one file named twice with the same rotation is no conflict; the other file is still recovered
    options = ImportOptions(task="coordination", mesh_frames=("a/bar.obj=-y,x,z", "./a//bar.obj=-y,x,z"))
    result = import_gti_cases([parse_gti_case(case)], tmp_path, options)
    how = {c.label: (c.rotation.name, c.how) for c in result.frames.choices.values()}
    assert how["a/bar.obj"] == ("-y,x,z", "given") and how["b/bar.obj"][1] == "recovered"


def _cube(name, x, **kw) -> ObjectSpec:
    return ObjectSpec(name=name, shape="cube", size=(0.04, 0.04, 0.04), position=(x, 0.0, 0.02), **kw)


def test_export_checks_every_object_before_writing_any_file(tmp_path, cube_dir):
    meshes, case = tmp_path / "out-meshes", tmp_path / "case.txt"
    scene = Scene("s", objects=[_cube("a", 0.5, target=True), _cube("b", 0.6),
                                ObjectSpec(name="m", mesh=str(cube_dir / "0.obj"), position=(0.4, 0.0, 0.02))])
    with pytest.raises(SceneError, match="only project blocks") as info:
        export_gti_case(scene, case, meshes)
    assert info.value.field == "objects[2]"
    assert not meshes.exists() and not case.exists()
    # a mesh file of another export in the way, for the second object's mesh: the first one's is not written
    meshes.mkdir()
    (meshes / "cuboid_40x40x30.obj").write_text("v 0 0 0\n")
    bar = ObjectSpec(name="b", shape="cuboid", size=(0.04, 0.04, 0.03), position=(0.6, 0.0, 0.015))
    scene = Scene("s", objects=[_cube("a", 0.5, target=True), bar])
    with pytest.raises(SceneError, match="exists with other content"):
        export_gti_case(scene, case, meshes)
    assert sorted(p.name for p in meshes.iterdir()) == ["cuboid_40x40x30.obj"] and not case.exists()
    (meshes / "cuboid_40x40x30.obj").unlink()
    export_gti_case(scene, case, meshes)
    assert sorted(p.name for p in meshes.iterdir()) == ["cube_40x40x40.obj", "cuboid_40x40x30.obj"]
    assert len(case.read_text().splitlines()) == 2


def test_scene_files_are_written_all_or_none(tmp_path):
    (tmp_path / "blocker").write_text("a file where a folder is needed")
    first, second = tmp_path / "new" / "one.yaml", tmp_path / "blocker" / "two.yaml"
    with pytest.raises(OSError):
        write_scene_files(["a: 1\n", "b: 2\n"], [first, second])
    assert not first.exists() and not (tmp_path / "new").exists()
    (tmp_path / "kept.yaml").write_text("old\n")   # a file that was there before is replaced, not deleted
    assert write_scene_files(["a: 1\n"], [tmp_path / "kept.yaml"]) == [tmp_path / "kept.yaml"]
    assert (tmp_path / "kept.yaml").read_text() == "a: 1\n"


@pytest.mark.parametrize("name, task", [
    ("coordination-03.txt", "coordination"), ("exploration-10-obj-2.txt", "exploration"),
    ("Exploration_04.txt", "exploration"), ("gti-coordination-1.txt", "coordination"),
    ("coordination00.txt", "coordination"), ("search-and-grasp-2.txt", "search-and-grasp"),
    ("search_and_grasp.txt", "search-and-grasp"), ("case.txt", None), ("test-10-obj-01.txt", None),
    ("explorations.txt", None), ("preexploration-1.txt", None), ("coordination-vs-exploration.txt", None),
    ("exploration-2-exploration.txt", "exploration"),
])
def test_task_from_the_case_name(name, task):
    assert task_from_name(f"cases/{name}") == task


def test_case_tasks_need_the_option_only_where_a_name_says_none(tmp_path):
    def case(name):
        (tmp_path / name).write_text("red 0.obj -0.5 0 0.02 0 0 0\n")
        return parse_gti_case(tmp_path / name)

    named = [case("exploration-1.txt"), case("coordination-2.txt")]
    assert case_tasks(named, None) == ["exploration", "coordination"]
    assert case_tasks(named[1:], "coordination") == ["coordination"]
    assert case_tasks([case("c.txt")], "search-and-grasp") == ["search-and-grasp"]
    silent = [case(f"c{k}.txt") for k in range(5)]
    with pytest.raises(SceneError, match=r"needed: the file names of c0.txt, c1.txt, c2.txt and 2 more do not") as info:
        case_tasks(named + silent, None)
    assert info.value.source == "--task" and "--task (coordination, exploration, search-and-grasp)" in info.value.fix
    with pytest.raises(SceneError, match="exploration contradicts the case file name: coordination-2.txt says "
                                         "coordination\n") as info:
        case_tasks(named + silent, "exploration")
    assert info.value.source == "--task" and "leave --task out" in info.value.fix
    with pytest.raises(SceneError, match="unknown task 'coordinate'"):
        case_tasks(named, "coordinate")
