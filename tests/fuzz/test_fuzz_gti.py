"""Malformed GTI / VPG test cases (and odd import options): the parser, the importer and 'iosg scenes
import-gti' fail with a message naming the case (or the option, or the mesh), leave nothing at --out, and
what they do write loads."""

from __future__ import annotations

import contextlib
import io

import pytest
from hypothesis import given
from hypothesis import strategies as st

from iosg_cli.scene.gti_import import parse_gti_case
from iosg_cli.scene.loader import load_scene
from iosg_cli.scene.schema import TASKS
from iosg_cli.sim.shapes import watertight_obj

from .harness import assert_no_traceback, expect_clean, fresh_dir, fuzz, listing, run_iosg, time_limit
from .strategies import (CLI_MESH_SCALES, DEGENERATE_TEXTS, MESH_FRAMES, MESH_SCALES, TARGETS, case_files)

pytestmark = pytest.mark.fuzz

OPTION_NAMES = ["--target", "--mesh-scale", "--mesh-frame", "--task", "--out", "--mesh-dir"]
TASK_VALUES = st.sampled_from(TASKS * 3 + (None, "coordinate", ""))


@pytest.fixture(scope="module")
def gti_meshes(fuzz_root):
    """The mesh folder: three good block meshes (one in a subfolder), degenerate ones, and a mesh outside."""
    root = fuzz_root / "gti"
    meshes = root / "meshes"
    (meshes / "sub").mkdir(parents=True)
    (meshes / "0.obj").write_text(watertight_obj("cube", (0.04, 0.04, 0.04)))
    (meshes / "1.obj").write_text(watertight_obj("cuboid", (0.08, 0.04, 0.03)))
    (meshes / "sub" / "2.obj").write_text(watertight_obj("triangle", (0.05, 0.05, 0.04)))
    for name, text in DEGENERATE_TEXTS.items():
        (meshes / name).write_text(text)
    (root / "outside.obj").write_text(watertight_obj("cube", (0.04, 0.04, 0.04)))
    return meshes


@fuzz()
@given(case=case_files())
def test_parse_gti_case_succeeds_or_names_the_file(fuzz_root, case):
    with fresh_dir(fuzz_root) as folder:
        path = case.write(folder)
        expect_clean(lambda: parse_gti_case(path), [path])


@fuzz()
@given(case=case_files(), task=TASK_VALUES, target=TARGETS, scale=MESH_SCALES, frames=MESH_FRAMES,
       as_is=st.booleans())
def test_import_gti_command_in_process(fuzz_root, gti_meshes, case, task, target, scale, frames, as_is):
    """The command's own code (no settling): an IosgError naming the case, an option or the mesh, with nothing
    written; or a scene file that loads."""
    from iosg_cli.commands.scenes import import_gti

    with fresh_dir(fuzz_root) as folder:
        path = case.write(folder)
        out_dir = folder / "out"
        out_dir.mkdir()
        out = out_dir / "scene.yaml"

        def call():
            with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
                import_gti(cases=[path], mesh_dir=gti_meshes, out=out, task=task, target=target, mesh_scale=scale,
                           mesh_frame=list(frames), as_is=as_is, settle=False)

        error = expect_clean(call, [path, gti_meshes, *OPTION_NAMES])
        if error is not None:
            assert listing(out_dir) == [], f"{error}\nbut the command left {listing(out_dir)} in --out's folder"
        else:
            with time_limit():
                load_scene(out)


@fuzz(cli=True)
@given(case=case_files(), target=TARGETS, scale=CLI_MESH_SCALES, frames=MESH_FRAMES)
def test_iosg_scenes_import_gti(fuzz_root, gti_meshes, case, target, scale, frames):
    with fresh_dir(fuzz_root) as folder:
        path = case.write(folder)
        out_dir = folder / "out"
        out_dir.mkdir()
        out = out_dir / "scene.yaml"
        args = ["scenes", "import-gti", path, "--mesh-dir", gti_meshes, "--out", out, "--no-settle",
                "--mesh-scale", scale, "--task", "coordination"]
        if target is not None:
            args += ["--target", target]
        for frame in frames:
            args += ["--mesh-frame", frame]
        res = run_iosg(args)
        assert_no_traceback(res)
        assert res.returncode in (0, 2), f"exit {res.returncode}:\n{res.stderr[-2000:]}"
        if res.returncode == 2:
            assert listing(out_dir) == [], f"exit 2 but --out's folder holds {listing(out_dir)}"
            names = [str(path), str(gti_meshes), *OPTION_NAMES]
            assert any(n in res.stderr for n in names), f"stderr names none of {names}:\n{res.stderr[-2000:]}"
        else:
            with time_limit():
                load_scene(out)
