"""iosg scenes: shipped group names, and outputs that would replace an input."""

import shutil
import subprocess
import sys

import pytest

from iosg_cli.scene.loader import load_scene
from iosg_cli.scene.shipped import shipped_root


def iosg(*args, **kw):
    return subprocess.run([sys.executable, "-m", "iosg_cli", *args], capture_output=True, text=True, **kw)


def import_gti(*args, **kw):
    """``iosg scenes import-gti`` on cases whose names say no task, as coordination cases."""
    return iosg("scenes", "import-gti", "--task", "coordination", *args, **kw)


def test_validate_takes_shipped_group_names(tmp_path):
    res = iosg("scenes", "validate", "all", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert res.stdout.count("ok  ") == 18      # coordination 8, exploration 4, confusing 6
    res = iosg("scenes", "validate", "coordination", "training", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert res.stdout.count("ok  ") == 8 + len(list((shipped_root() / "training").glob("*.yaml")))
    res = iosg("scenes", "validate", "exploration/exploration-02", cwd=tmp_path)
    assert res.returncode == 0 and res.stdout.count("ok  ") == 1
    res = iosg("scenes", "validate", "nonesuch", cwd=tmp_path)
    assert res.returncode == 2 and "no scene file matches" in res.stderr and "Traceback" not in res.stderr


@pytest.fixture
def scene_copy(tmp_path):
    path = tmp_path / "s.yaml"
    shutil.copy(shipped_root() / "coordination" / "coordination-01.yaml", path)
    return path


@pytest.mark.parametrize("command", [["render"], ["export-gti", "--mesh-dir", "meshes"]])
def test_scene_commands_refuse_to_overwrite_their_input(scene_copy, command):
    before = scene_copy.read_bytes()
    res = iosg("scenes", command[0], str(scene_copy), "--out", str(scene_copy), *command[1:], cwd=scene_copy.parent)
    assert res.returncode == 2, res.stdout + res.stderr
    assert "would replace the input" in res.stderr and "--out" in res.stderr and "fix:" in res.stderr
    assert "Traceback" not in res.stderr
    assert scene_copy.read_bytes() == before


def test_import_gti_refuses_to_overwrite_a_case_or_a_mesh(tmp_path, bar_meshes):
    meshes = bar_meshes
    case = tmp_path / "c.txt"
    case.write_text("red bar.obj -0.5 0 0.015 0 0 0\n")
    saved = case.read_text(), (meshes / "bar.obj").read_text()
    for out in (case, meshes / "bar.obj"):
        res = import_gti(str(case), "--mesh-dir", str(meshes), "--out", str(out))
        assert res.returncode == 2 and "would replace the input" in res.stderr, res.stderr
    assert (case.read_text(), (meshes / "bar.obj").read_text()) == saved


def test_import_gti_mesh_frame_option_errors(tmp_path, bar_meshes):
    meshes = bar_meshes
    case = tmp_path / "c.txt"
    case.write_text("red bar.obj -0.5 0 0.015 0 0 0\n")
    base = ["scenes", "import-gti", "--task", "coordination", str(case), "--mesh-dir", str(meshes),
            "--out", str(tmp_path / "s.yaml"),
            "--no-settle"]
    res = iosg(*base, "--mesh-frame", "other.obj=identity")
    assert res.returncode == 2 and "no case uses a mesh 'other.obj'" in res.stderr and "bar.obj" in res.stderr
    res = iosg(*base, "--mesh-frame", "bar.obj=x,y")
    assert res.returncode == 2 and "bad rotation" in res.stderr and "x,-z,y" in res.stderr
    res = iosg(*base, "--mesh-frame", "bar.obj")
    assert res.returncode == 2 and "MESH=ROTATION" in res.stderr
    assert not (tmp_path / "s.yaml").exists()
    res = iosg(*base, "--mesh-frame", "bar.obj=z,x,y")
    assert res.returncode == 0, res.stderr
    assert "z,x,y" in res.stdout and "given" in res.stdout        # its 4 cm side up, centred 1.5 cm high:
    assert "red0 reaches 5.0 mm into the table" in res.stdout


@pytest.fixture
def bar_meshes(mesh_folder):
    return mesh_folder("bar.obj", "cuboid", (0.08, 0.04, 0.03))


def test_import_gti_writes_no_scene_until_every_case_is_valid(tmp_path, bar_meshes):
    cases = tmp_path / "cases"
    cases.mkdir()
    (cases / "a.txt").write_text("red bar.obj -0.5 0 0.015 0 0 0\n")
    (cases / "b.txt").write_text("block bar.obj -0.5 0.1 0.015 0 0 0\nred bar.obj 3.5 0 0.015 0 0 0\n")
    (cases / "c.txt").write_text("red bar.obj -0.5 0 -5 0 0 0\n")
    out = tmp_path / "scenes"
    res = import_gti(str(cases), "--mesh-dir", str(bar_meshes), "--out", str(out), "--no-settle")
    assert res.returncode == 2, res.stdout + res.stderr
    assert f"{cases / 'b.txt'}: line 2: position x 3.5, y 0 is outside the workspace" in res.stderr
    assert ".yaml" not in res.stderr and "Traceback" not in res.stderr and "fix:" in res.stderr
    assert not out.exists()
    res = import_gti(str(cases / "c.txt"), "--mesh-dir", str(bar_meshes),
               "--out", str(tmp_path / "c.yaml"), "--no-settle")
    assert res.returncode == 2 and "c.txt: line 1: height z = -5.0 is outside" in res.stderr, res.stderr
    assert not (tmp_path / "c.yaml").exists()
    (cases / "b.txt").write_text("block bar.obj -0.5 0.1 0.015 0 0 0\nred bar.obj -0.5 0 0.015 0 0 0\n")
    (cases / "c.txt").unlink()
    res = import_gti(str(cases), "--mesh-dir", str(bar_meshes), "--out", str(out), "--no-settle")
    assert res.returncode == 0, res.stderr
    assert sorted(p.name for p in out.iterdir()) == ["a.yaml", "b.yaml"] and f"wrote {out / 'b.yaml'}" in res.stdout


@pytest.mark.parametrize("scale", ["-1", "0", "nan", "1000"])
def test_import_gti_rejects_a_mesh_scale_out_of_range(tmp_path, bar_meshes, scale):
    case = tmp_path / "c.txt"
    case.write_text("red bar.obj -0.5 0 0.015 0 0 0\n")
    out = tmp_path / "s.yaml"
    res = import_gti(str(case), "--mesh-dir", str(bar_meshes), "--out", str(out),
               f"--mesh-scale={scale}", "--no-settle")
    assert res.returncode == 2, (res.returncode, res.stderr[-2000:])      # not 134: coacd's assertion aborts
    assert "--mesh-scale" in res.stderr and "Traceback" not in res.stderr
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["c.txt", "meshes"]


def test_import_gti_reports_conflicting_mesh_frames(tmp_path, bar_meshes):
    case = tmp_path / "c.txt"
    case.write_text("red bar.obj -0.5 0 0.015 0 0 0\n")
    res = import_gti(str(case), "--mesh-dir", str(bar_meshes), "--out", str(tmp_path / "s.yaml"),
               "--mesh-frame", "bar.obj=z,x,y", "--mesh-frame", "bar.obj=identity", "--no-settle")
    assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
    assert "--mesh-frame: two rotations for mesh bar.obj: 'bar.obj=z,x,y' and 'bar.obj=identity'" in res.stderr
    assert "fix: give each mesh file one --mesh-frame" in res.stderr and not (tmp_path / "s.yaml").exists()


def test_import_gti_takes_each_cases_task_from_its_name(tmp_path, bar_meshes):
    cases, out = tmp_path / "cases", tmp_path / "scenes"
    cases.mkdir()
    for name in ("exploration-01", "coordination-02", "exploration-10-obj-3"):
        (cases / f"{name}.txt").write_text("red bar.obj -0.5 0 0.015 0 0 0\n")
    res = iosg("scenes", "import-gti", str(cases), "--mesh-dir", str(bar_meshes), "--out", str(out), "--no-settle")
    assert res.returncode == 0, res.stderr
    tasks = {p.stem: load_scene(p).task for p in out.glob("*.yaml")}
    assert tasks == {"exploration-01": "exploration", "coordination-02": "coordination",
                     "exploration-10-obj-3": "exploration"}       # all were coordination before
    assert "task exploration (from the file name)" in " ".join(res.stdout.split())
    # a name that says no task needs --task; a --task that contradicts a name is refused; nothing is written
    shutil.rmtree(out)
    (cases / "case-7.txt").write_text("red bar.obj -0.5 0 0.015 0 0 0\n")
    res = iosg("scenes", "import-gti", str(cases), "--mesh-dir", str(bar_meshes), "--out", str(out), "--no-settle")
    assert res.returncode == 2 and "Traceback" not in res.stderr and not out.exists()
    assert "--task: needed: the file name of case-7.txt does not say the task" in res.stderr
    assert "fix: pass --task (coordination, exploration, search-and-grasp)" in res.stderr
    res = iosg("scenes", "import-gti", str(cases), "--mesh-dir", str(bar_meshes), "--out", str(out), "--no-settle",
               "--task", "coordination")
    assert res.returncode == 2 and not out.exists()
    assert ("--task: coordination contradicts the case file names: exploration-01.txt says exploration, "
            "exploration-10-obj-3.txt says exploration") in res.stderr
    res = iosg("scenes", "import-gti", str(cases / "case-7.txt"), "--mesh-dir", str(bar_meshes),
               "--out", str(tmp_path / "c.yaml"), "--no-settle", "--task", "exploration")
    assert res.returncode == 0 and load_scene(tmp_path / "c.yaml").task == "exploration", res.stderr


def test_import_gti_refuses_a_mesh_link_that_leads_out_of_the_mesh_folder(tmp_path, bar_meshes):
    outside = tmp_path / "outside"
    outside.mkdir()
    shutil.copy(bar_meshes / "bar.obj", outside / "secret.obj")
    (bar_meshes / "link.obj").symlink_to(outside / "secret.obj")
    (bar_meshes / "sub").symlink_to(outside, target_is_directory=True)
    (bar_meshes / "alias.obj").symlink_to("bar.obj")                  # a link inside the folder is fine
    case, out = tmp_path / "c.txt", tmp_path / "s.yaml"
    for mesh in ("link.obj", "sub/secret.obj"):
        case.write_text(f"block bar.obj -0.5 0.1 0.015 0 0 0\nred {mesh} -0.5 0 0.015 0 0 0\n")
        res = import_gti(str(case), "--mesh-dir", str(bar_meshes), "--out", str(out), "--no-settle")
        assert res.returncode == 2 and "Traceback" not in res.stderr and not out.exists(), res.stderr
        assert (f"{case}: line 2: mesh '{mesh}' is a link to '{(outside / 'secret.obj').resolve()}', outside "
                f"--mesh-dir {bar_meshes}") in res.stderr and "fix: copy the mesh file into --mesh-dir" in res.stderr
    case.write_text("red alias.obj -0.5 0 0.015 0 0 0\n")
    res = import_gti(str(case), "--mesh-dir", str(bar_meshes), "--out", str(out), "--no-settle")
    assert res.returncode == 0, res.stderr
    assert load_scene(out).objects[0].mesh == str((bar_meshes / "bar.obj").resolve())
