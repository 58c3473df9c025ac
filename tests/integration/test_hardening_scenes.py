"""Hostile scene files, meshes and test cases: one clear message, no traceback, no hang, nothing half-written."""

import json
import subprocess
import sys
import time

import numpy as np
import pytest

from iosg_cli.errors import IosgError, SceneError, SimulationError
from iosg_cli.scene.gti_import import parse_gti_case
from iosg_cli.scene.loader import load_scene
from iosg_cli.scene.quote import quote
from iosg_cli.scene.safe_yaml import MAX_VALUES
from iosg_cli.scene.schema import ObjectSpec, Scene
from iosg_cli.sim.meshes import MAX_FACES, check_mesh
from iosg_cli.sim.shapes import watertight_obj

GOOD = """\
name: small
objects:
  - name: target
    {kind}
    position: [0.5, 0.0, 0.02]
    target: true
"""


def iosg(*args, **kw):
    return subprocess.run([sys.executable, "-m", "iosg_cli", *args], capture_output=True, text=True, timeout=120, **kw)


def scene(tmp_path, name="s.yaml", kind="shape: cube", text=None):
    path = tmp_path / name
    path.write_text(text if text is not None else GOOD.format(kind=kind))
    return path


def bomb(levels: int) -> str:
    """A 'billion laughs' scene: each anchor lists the previous one 9 times; ``name`` uses the last."""
    lines = ["name:", '  - &l0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    lines += [f"  - &l{k} [{', '.join([f'*l{k - 1}'] * 9)}]" for k in range(1, levels)]
    return "\n".join(lines) + "\nobjects: [{name: t, shape: cube, position: [0.5, 0, 0.02], target: true}]\n"


def refused(path, *words, field=None):
    with pytest.raises(SceneError) as info:
        load_scene(path)
    err = info.value
    assert err.source == str(path) and "fix:" in str(err), str(err)
    for word in words:
        assert word in str(err), str(err)
    if field is not None:
        assert err.field == field, err.field
    assert len(str(err)) < 600 + 2 * len(str(path)), len(str(err))      # short: the paths and a line or two
    return err


# 1. scene files that are not scenes


def test_binary_scene_file_is_refused(tmp_path):
    path = tmp_path / "b.yaml"
    path.write_bytes(b"name: \xe1\x00\xff\xfe binary")
    refused(path, "not a text file", "0xe1 at offset 6", "UTF-8")


def test_validate_folder_reports_every_file_and_checks_the_rest(tmp_path):
    folder = tmp_path / "scenes"
    folder.mkdir()
    scene(folder, "a.yaml")
    (folder / "b.yaml").write_bytes(bytes(range(256)) * 4)
    (folder / "c.yaml").write_text("name: [[[[\n")
    scene(folder, "d.yaml")
    res = iosg("scenes", "validate", str(folder))
    assert res.returncode == 1, res.stderr
    assert "Traceback" not in res.stderr
    assert res.stdout.count("ok  ") == 2 and "a.yaml" in res.stdout and "d.yaml" in res.stdout
    assert f"{folder / 'b.yaml'}: not a text file" in res.stderr
    assert f"{folder / 'c.yaml'}: line 2" in res.stderr and "not valid YAML" in res.stderr
    assert "2 of 4 scene file(s) are invalid" in res.stderr


def test_deeply_nested_brackets_are_refused_quickly(tmp_path):
    path = scene(tmp_path, text="name: " + "[" * 100_000 + "\n")
    err = refused(path, "nested more than 64 levels deep", "extra brackets")
    assert err.field.startswith("line 1, column")
    path = scene(tmp_path, "d2.yaml", text="name: " + "[" * 70 + "]" * 70 + "\n")   # under libyaml's own limit
    refused(path, "nested more than 64 levels deep")


def test_alias_bomb_is_refused_without_expanding_it(tmp_path):
    path = scene(tmp_path, text=bomb(7))                      # 9**7 = 4.8 million strings once expanded
    start = time.perf_counter()
    err = refused(path, f"YAML aliases expand this part to more than {MAX_VALUES} values", "anchors (&name)")
    assert time.perf_counter() - start < 5
    assert err.field.startswith("line ")
    refused(scene(tmp_path, "cycle.yaml", text="name: &a [1, *a]\n"), "refers to the list or mapping that holds it")


def test_values_in_messages_are_cut_short(tmp_path):
    err = refused(scene(tmp_path, text=bomb(4)), "must be a non-empty string", field="name")   # 6561 strings: allowed
    assert err.message.startswith("must be a non-empty string, got [['lol', 'lol'")
    assert err.message.endswith("...") and len(err.message) < 150
    long_name = scene(tmp_path, "long.yaml", text=GOOD.format(kind="shape: " + "x" * 100_000))
    err = refused(long_name, field="objects[0].shape")
    assert "unknown value 'xxxx" in err.message and len(err.message) < 150
    looped = []
    looped.append(looped)
    assert quote(looped).endswith("...") and len(quote(looped)) == 83
    assert quote({"a": [1, 2.5, None]}) == "{'a': [1, 2.5, None]}"


def test_cli_output_stays_short_for_hostile_files(tmp_path):
    files = [scene(tmp_path, "deep.yaml", text="name: " + "[" * 100_000 + "\n"),
             scene(tmp_path, "bomb.yaml", text=bomb(7)), scene(tmp_path, "bomb4.yaml", text=bomb(4))]
    res = iosg("scenes", "validate", *map(str, files))
    assert res.returncode == 1 and "Traceback" not in res.stderr
    assert len(res.stdout + res.stderr) < 2000, len(res.stderr)
    assert all(f"{f}:" in res.stderr for f in files) and "3 of 3" in res.stderr


def test_very_large_file_is_refused_with_its_size(tmp_path):
    path = scene(tmp_path, text="name: x\n# " + "x" * (11 * 1024 * 1024) + "\n")
    refused(path, "the file is 11.5 MB, over the 10 MB limit")


@pytest.mark.parametrize("value, words", [
    ("2001-02-30", "cannot read the value (day is out of range"),
    ("!!int 0x", "cannot read the value"),
    ("!!float", "cannot read the value"),
    ("1" * 5000, "cannot read the value"),
    ("1" + "0" * 400, "must be finite"),
])
def test_values_python_cannot_build_are_refused(tmp_path, value, words):
    refused(scene(tmp_path, text=f"max_motions: {value}\n" + GOOD.format(kind="shape: cube")), words)


def test_odd_paths_and_markup_are_reported(tmp_path):
    refused(scene(tmp_path, kind="mesh: ~nobody-here/x.obj"), "cannot use the path", field="objects[0].mesh")
    refused(scene(tmp_path, kind="mesh: " + "x" * 5000 + ".obj"), "File name too long", field="objects[0].mesh")
    path = scene(tmp_path, "markup.yaml", text=GOOD.format(kind="shape: cube") + "task: '[/bold] [red]x'\n")
    res = iosg("scenes", "validate", str(path))
    assert res.returncode == 1 and "Traceback" not in res.stderr
    assert "unknown value '[/bold] [red]x'" in res.stderr


def test_camera_without_a_viewing_direction_is_refused(tmp_path):
    text = GOOD.format(kind="shape: cube")
    refused(scene(tmp_path, text=text + "camera: {eye: [0.5, 0, 0.5], target: [0.5, 0, 0.5]}\n"), "same point",
            field="camera.target")
    refused(scene(tmp_path, text=text + "camera: {near: 0.5, far: 0.2}\n"), "not below far", field="camera.far")


# 2. description


@pytest.mark.parametrize("value", ["[1, 2]", "{a: 1}", "12", "true"])
def test_description_must_be_text(tmp_path, value):
    path = scene(tmp_path, text=GOOD.format(kind="shape: cube") + f"description: {value}\n")
    refused(path, "must be text", "quote it", field="description")
    assert load_scene(scene(tmp_path, "ok.yaml", text=GOOD.format(kind="shape: cube") + "description: 'a: b'\n")
                      ).description == "a: b"


# 3. meshes


def write_obj(folder, name, vertices, faces):
    path = folder / name
    path.write_text("".join(f"v {x} {y} {z}\n" for x, y, z in vertices) +
                    "".join(f"f {' '.join(str(i) for i in f)}\n" for f in faces))
    return path


@pytest.fixture
def bad_meshes(tmp_path):
    m = tmp_path / "m"
    m.mkdir()
    write_obj(m, "tri.obj", [(0, 0, 0), (0.04, 0, 0), (0, 0.04, 0)], [(1, 2, 3)])
    square = [(0, 0, 0), (0.04, 0, 0), (0.04, 0.04, 0), (0, 0.04, 0)]
    write_obj(m, "flat.obj", square, [(1, 2, 3), (1, 3, 4), (3, 2, 1), (4, 3, 1)])     # closed, two-sided, flat
    (m / "garbage.obj").write_bytes(bytes(range(128, 256)) * 8)
    (m / "empty.obj").write_text("")
    (m / "folder.obj").mkdir()
    write_obj(m, "huge.obj", [(0, 0, 0), (0.04, 0, 0), (0, 0.04, 0), (0, 0, 0.04)], [(1, 2, 3)] * (MAX_FACES + 1))
    (m / "cube.obj").write_text(watertight_obj("cube", (0.04, 0.04, 0.04)))
    return m


@pytest.mark.parametrize("mesh, words", [
    ("tri.obj", "has only 3 distinct vertices"),
    ("flat.obj", "is flat: all its vertices lie in one plane"),
    ("garbage.obj", "not a text OBJ file: byte 0x80 at offset 0"),
    ("empty.obj", "has no faces"),
    ("folder.obj", "is a folder, not a mesh file"),
    ("huge.obj", f"has {MAX_FACES + 1} faces (over {MAX_FACES})"),
])
def test_unusable_meshes_fail_validation(tmp_path, bad_meshes, mesh, words):
    path = scene(tmp_path, kind=f"mesh: m/{mesh}")
    err = refused(path, words, field="objects[0].mesh")
    assert mesh in err.message and "charset" not in str(err) and "not found" not in str(err)
    if mesh == "huge.obj":
        assert "simplify the mesh" in err.fix


def test_validate_cli_names_mesh_field_and_fix(tmp_path, bad_meshes):
    bad = scene(tmp_path, "bad.yaml", text=GOOD.format(kind="shape: cube") +
                "  - {name: o, mesh: m/flat.obj, position: [0.5, 0.1, 0.02]}\n")
    good = scene(tmp_path, "good.yaml", kind="mesh: m/cube.obj")
    res = iosg("scenes", "validate", str(bad), str(good))
    assert res.returncode == 1 and "Traceback" not in res.stderr and "QhullError" not in res.stderr
    assert f"{bad}: objects[1].mesh: mesh {bad_meshes / 'flat.obj'} is flat" in res.stderr and "fix:" in res.stderr
    assert f"ok  {good}" in res.stdout


def test_mesh_check_is_cached_by_content(tmp_path, bad_meshes):
    cache = tmp_path / "cache"
    first = check_mesh(bad_meshes / "cube.obj", cache)
    records = list((cache / "meshes").glob("*.json"))
    assert len(records) == 1 and json.loads(records[0].read_text())["faces"] == first.faces == 12
    assert check_mesh(bad_meshes / "cube.obj", cache) == first
    with pytest.raises(SimulationError):
        check_mesh(bad_meshes / "flat.obj", cache)
    assert len(list((cache / "meshes").glob("*.json"))) == 1           # failures are not recorded as usable


@pytest.mark.parametrize("mesh", ["tri.obj", "flat.obj"])
def test_simulator_refuses_a_degenerate_mesh_clearly(tmp_path, bad_meshes, mesh):
    from iosg_cli.sim.env import TabletopEnv

    unchecked = Scene(name="x", objects=[ObjectSpec(name="t", mesh=str(bad_meshes / mesh), position=(0.5, 0, 0.02),
                                                    target=True)])
    with pytest.raises(SimulationError) as info, TabletopEnv() as env:
        env.load(unchecked, np.random.default_rng(0))
    assert info.value.source == str(bad_meshes / mesh) and "fix:" in str(info.value)


# 4. import-gti


@pytest.fixture
def gti(tmp_path, mesh_folder):
    meshes = mesh_folder("bar.obj", "cuboid", (0.08, 0.04, 0.03))
    write_obj(meshes, "tri.obj", [(0, 0, 0), (0.04, 0, 0), (0, 0.04, 0)], [(1, 2, 3)])
    (tmp_path / "secret.obj").write_text((meshes / "bar.obj").read_text())

    def run(lines: str, *options):
        case = tmp_path / "c.txt"
        case.write_text(lines)
        out = tmp_path / "out.yaml"
        res = iosg("scenes", "import-gti", "--task", "coordination", str(case), "--mesh-dir", str(meshes),
                   "--out", str(out), "--no-settle", *options)
        assert "Traceback" not in res.stderr and not out.exists(), res.stderr
        return res, case
    return run


@pytest.mark.parametrize("mesh, words", [
    ("../secret.obj", "leaves the mesh folder with '..'"),
    ("{abs}", "is an absolute path"),
    ("~/bar.obj", "starts with '~'"),
])
def test_import_refuses_mesh_names_outside_the_mesh_folder(gti, tmp_path, mesh, words):
    name = mesh.format(abs=tmp_path / "secret.obj")
    res, case = gti(f"block bar.obj -0.5 0.1 0.015 0 0 0\nred {name} -0.5 0 0.015 0 0 0\n")
    assert res.returncode == 2
    assert f"{case}: line 2: mesh '{name}' {words}" in res.stderr and "fix: name the mesh file" in res.stderr


@pytest.mark.parametrize("scale", ["1e-5", "inf", "-0.0"])
def test_import_refuses_bad_mesh_scales_before_writing(gti, scale):
    res, _ = gti("red bar.obj -0.5 0 0.015 0 0 0\n", f"--mesh-scale={scale}")
    assert res.returncode == 2 and "--mesh-scale" in res.stderr


def test_import_cites_the_case_line_for_a_degenerate_mesh_or_a_far_object(gti):
    res, case = gti("block bar.obj -0.5 0.1 0.015 0 0 0\nred tri.obj -0.5 0 0.015 0 0 0\n")
    assert res.returncode == 2 and f"{case}: line 2: mesh " in res.stderr, res.stderr
    assert "has only 3 distinct vertices" in res.stderr and "fix:" in res.stderr
    res, case = gti("red bar.obj -0.5 0 0.015 0 0 0\nblock bar.obj -0.5 7 0.015 0 0 0\n")
    assert res.returncode == 2 and f"{case}: line 2: position x -0.5, y 7 is outside the workspace" in res.stderr


def test_case_files_that_are_not_text_are_refused(tmp_path):
    case = tmp_path / "c.txt"
    case.write_bytes(b"red bar.obj \xff\xfe -0.5 0 0.015 0 0 0\n")
    with pytest.raises(IosgError, match="not a text file: byte 0xff at offset 12"):
        parse_gti_case(case)
    with pytest.raises(IosgError, match="is a folder"):
        parse_gti_case(tmp_path)
