"""The importer turns a text case into the right poses, seen in the heightmap."""

import subprocess
import sys

import numpy as np
import pytest

from iosg_cli.scene.loader import load_scene
from iosg_cli.sim.env import TabletopEnv
from iosg_cli.sim.shapes import watertight_obj


def iosg(*args, **kw):
    return subprocess.run([sys.executable, "-m", "iosg_cli", *args], capture_output=True, text=True, **kw)


def import_gti(*args, **kw):
    """``iosg scenes import-gti`` on cases whose names say no task, as coordination cases."""
    return iosg("scenes", "import-gti", "--task", "coordination", *args, **kw)


@pytest.fixture
def mesh_dir(tmp_path):
    meshes = tmp_path / "meshes"
    meshes.mkdir()
    (meshes / "bar.obj").write_text(watertight_obj("cuboid", (0.08, 0.04, 0.03)))
    # the same block written in millimetres, as some block sets are
    mm = "\n".join(" ".join([parts[0]] + [f"{1000 * float(v):.3f}" for v in parts[1:]]) if parts[0] == "v"
                   else line for line in watertight_obj("cube", (0.04, 0.04, 0.04)).splitlines()
                   if (parts := line.split()))
    (meshes / "cube_mm.obj").write_text(mm + "\n")
    (meshes / "arch.obj").write_text(watertight_obj("arch", (0.10, 0.05, 0.05)))
    return meshes


def test_import_rotated_objects_footprints(tmp_path, mesh_dir):
    case = tmp_path / "case.txt"
    case.write_text(
        "red bar.obj -0.55 -0.10 0.015 0 0 1.5707963\n"      # yawed 90 deg: 4 cm along x, 8 cm along y
        "block cube_mm.obj -0.40 0.10 0.02 0 0 0\n"
        "block bar.obj -0.60 0.12 0.02 1.5707963 0 0\n")      # rolled 90 deg about x: stands 4 cm tall
    out = tmp_path / "scene.yaml"
    res = import_gti(str(case), "--mesh-dir", str(mesh_dir), "--out", str(out))
    assert res.returncode == 0, res.stderr
    scene = load_scene(out)
    target = scene.target()
    assert target.name == "red0"
    assert target.position == pytest.approx((0.45, -0.10, 0.015))
    assert scene.objects[1].position == pytest.approx((0.60, 0.10, 0.02))
    with TabletopEnv() as env:
        env.load(scene.__class__(**{**scene.__dict__, "jitter": type(scene.jitter)(0.0, 0.0)}), np.random.default_rng(0))
        obs = env.observe()
        gt = env.truth()
        seg = gt.seg_heightmap
        bodies = {o.name: o.body for o in env.objects.values()}
    rows, cols = np.nonzero(seg == bodies["red0"])
    assert abs((cols.max() - cols.min() + 1) - 20) <= 2       # 4 cm along x
    assert abs((rows.max() - rows.min() + 1) - 40) <= 2       # 8 cm along y
    rows, cols = np.nonzero(seg == bodies["block1"])           # mm mesh was scaled to metres
    assert abs((cols.max() - cols.min() + 1) - 20) <= 2 and abs((rows.max() - rows.min() + 1) - 20) <= 2
    stand = seg == bodies["block2"]
    assert obs.heightmaps.depth[stand].max() == pytest.approx(0.04, abs=0.004)
    rows, cols = np.nonzero(stand)
    assert abs((rows.max() - rows.min() + 1) - 15) <= 2       # its 3 cm side now lies along y


def test_imported_arch_keeps_its_opening(tmp_path, mesh_dir):
    case = tmp_path / "arch.txt"
    case.write_text("block arch.obj -0.5 0 0.025 0 0 0\nred bar.obj -0.5 0.2 0.015 0 0 0\n")
    out = tmp_path / "arch.yaml"
    assert import_gti(str(case), "--mesh-dir", str(mesh_dir), "--out", str(out),
                "--no-settle").returncode == 0
    scene = load_scene(out)
    with TabletopEnv() as env:
        env.load(scene, np.random.default_rng(0))
        arch = env.object_by_name("block0").body
        pos = env.pose(arch)[0]
        # a ray along y through the opening, 1 cm above the table, passes; one through the roof hits
        through = env.p.rayTest([pos[0], pos[1] - 0.1, 0.01], [pos[0], pos[1] + 0.1, 0.01])[0][0]
        roof = env.p.rayTest([pos[0], pos[1] - 0.1, 0.045], [pos[0], pos[1] + 0.1, 0.045])[0][0]
    assert through != arch and roof == arch


def test_import_errors_exit_non_zero(tmp_path, mesh_dir):
    case = tmp_path / "bad.txt"
    case.write_text("red nothere.obj -0.5 0 0.02 0 0 0\n")
    res = import_gti(str(case), "--mesh-dir", str(mesh_dir), "--out", str(tmp_path / "x.yaml"))
    assert res.returncode == 2
    assert "line 1" in res.stderr and "nothere.obj" in res.stderr and "fix:" in res.stderr
    assert not (tmp_path / "x.yaml").exists()


def test_vpg_case_with_target_line(tmp_path, mesh_dir):
    case = tmp_path / "vpg.txt"
    case.write_text("bar.obj 0.30 0.47 0.65 -0.55 -0.10 0.015 0 0 0\n"
                    "cube_mm.obj 0.88 0.35 0.33 -0.40 0.10 0.02 0 0 0.3\n")
    out = tmp_path / "vpg.yaml"
    res = import_gti(str(case), "--mesh-dir", str(mesh_dir), "--out", str(out), "--no-settle")
    assert res.returncode == 2 and "does not mark its target" in res.stderr and not out.exists()
    res = import_gti(str(case), "--mesh-dir", str(mesh_dir), "--out", str(out), "--no-settle",
               "--target", "2")
    assert res.returncode == 0, res.stderr
    scene = load_scene(out)
    assert scene.target().name == "object1" and scene.target().position == pytest.approx((0.60, 0.10, 0.02))
    assert scene.objects[0].color == pytest.approx((0.30, 0.47, 0.65), abs=0.003)   # stored as 0-255
    # the lone bar could as well lie turned a quarter on the table: the report says so
    row = next(line for line in res.stdout.splitlines() if "bar.obj" in line)
    assert "identity" in row and "-y,x,z" in row


def test_report_lists_what_is_inconsistent(tmp_path, mesh_dir):
    (mesh_dir / "tri.obj").write_text(watertight_obj("triangle", (0.05, 0.05, 0.04)))
    case = tmp_path / "bad.txt"
    case.write_text("red cube_mm.obj -0.40 0.10 0.04 0 0 0\n"          # 2 cm above the table, on nothing
                    "block tri.obj -0.60 -0.10 0.02 3.1415927 0 0\n"    # on its ridge
                    "block bar.obj -0.50 0.00 0.015 0 0 0\n"
                    "block bar.obj -0.50 0.03 0.015 0 0 0\n"           # 1 cm into the first bar
                    "block bar.obj -0.35 -0.12 0.008 0 0 0\n")         # 7 mm into the table
    res = import_gti(str(case), "--mesh-dir", str(mesh_dir), "--out", str(tmp_path / "s.yaml"),
               "--no-settle", "--mesh-frame-as-is")
    assert res.returncode == 0, res.stderr
    out = " ".join(res.stdout.split())
    for text in ("red0 floats 20.0 mm above its support", "block1 rests on an edge",
                 "block2 and block3 interpenetrate by 10.0 mm", "block4 reaches 7.0 mm into the table"):
        assert text in out
    # recovering instead turns the triangle's file frame over: it then stands on its base
    res = import_gti(str(case), "--mesh-dir", str(mesh_dir), "--out", str(tmp_path / "s.yaml"),
               "--no-settle")
    row = next(line for line in res.stdout.splitlines() if "tri.obj" in line)
    assert "recovered" in row and "identity" not in row and "rests on an edge" not in res.stdout


def test_a_side_touch_is_no_support(tmp_path, mesh_dir):
    case = tmp_path / "side.txt"
    case.write_text("block bar.obj -0.50 0.00 0.015 0 0 0\n"           # lying on the table, 3 cm high
                    "red cube_mm.obj -0.44 0.00 0.04 0 0 0\n"          # 2 cm up, its side against the bar's end
                    "block cube_mm.obj -0.50 0.00 0.05 0 0 0\n")       # on top of the bar: supported
    res = import_gti(str(case), "--mesh-dir", str(mesh_dir), "--out", str(tmp_path / "s.yaml"),
               "--no-settle", "--mesh-frame-as-is")
    assert res.returncode == 0, res.stderr
    out = " ".join(res.stdout.split())
    assert "red1 floats 20.0 mm above its support" in out
    assert "block2 floats" not in out and "interpenetrate" not in out


def test_report_says_what_decides_an_ambiguous_frame(tmp_path, mesh_dir):
    lone, bridge = tmp_path / "coordination-lone.txt", tmp_path / "coordination-bridge.txt"
    lone.write_text("red bar.obj -0.5 0 0.015 0 0 0\n")          # alone on the table: could lie turned a quarter
    bridge.write_text("block cube_mm.obj -0.545 0 0.02 0 0 0\n"   # the bar across two cubes 9 cm apart:
                      "block cube_mm.obj -0.455 0 0.02 0 0 0\n"   # turned a quarter it would not reach them
                      "red bar.obj -0.5 0 0.055 0 0 0\n")
    res = iosg("scenes", "import-gti", str(lone), "--mesh-dir", str(mesh_dir), "--out", str(tmp_path / "a.yaml"),
               "--no-settle")
    assert res.returncode == 0, res.stderr
    out = " ".join(res.stdout.split())
    assert ("ambiguous: other rotations of bar.obj fit this case as well (the 'also fits' column). Importing all "
            "the cases that use these meshes in one call (their folder) decides more frames than one case at a "
            "time; or fix a rotation with --mesh-frame MESH=ROTATION.") in out
    res = iosg("scenes", "import-gti", str(lone), str(bridge), "--mesh-dir", str(mesh_dir),
               "--out", str(tmp_path / "both"), "--no-settle")
    assert res.returncode == 0, res.stderr
    row = next(line for line in res.stdout.splitlines() if "bar.obj" in line)
    assert "identity" in row and "-y,x,z" not in row and "ambiguous" not in res.stdout
    res = iosg("scenes", "import-gti", str(lone), "--mesh-dir", str(mesh_dir), "--out", str(tmp_path / "a.yaml"),
               "--no-settle", "--mesh-frame", "bar.obj=identity")
    assert res.returncode == 0 and "ambiguous" not in res.stdout, res.stderr
