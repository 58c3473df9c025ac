"""Malformed scene files: load_scene and 'iosg scenes validate' fail with a message naming the file, never a
traceback."""

from __future__ import annotations

import contextlib
import io

import pytest
import typer
from hypothesis import given

from iosg_cli.scene.loader import load_scene

from .harness import assert_no_traceback, expect_clean, fresh_dir, fuzz, run_iosg, time_limit
from .strategies import scene_files

pytestmark = pytest.mark.fuzz


@fuzz()
@given(case=scene_files())
def test_load_scene_succeeds_or_names_the_file(fuzz_root, case):
    with fresh_dir(fuzz_root) as folder:
        path = case.write(folder)
        expect_clean(lambda: load_scene(path), [path])


@fuzz()
@given(case=scene_files())
def test_validate_command_reports_the_file(fuzz_root, case):
    """The command's own code (in-process, stderr captured): exit 1 and the file named, or ok."""
    from iosg_cli.commands.scenes import validate

    with fresh_dir(fuzz_root) as folder:
        path = case.write(folder)
        err = io.StringIO()
        with time_limit(), contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            try:
                validate([str(path)])
                code = 0
            except typer.Exit as exc:
                code = exc.exit_code
        assert code in (0, 1)
        if code == 1:
            assert str(path) in err.getvalue(), f"the output does not name {path}:\n{err.getvalue()}"


@fuzz(cli=True)
@given(case=scene_files())
def test_iosg_scenes_validate(fuzz_root, case):
    with fresh_dir(fuzz_root) as folder:
        path = case.write(folder)
        res = run_iosg(["scenes", "validate", path])
        assert_no_traceback(res)
        assert res.returncode in (0, 1), f"exit {res.returncode}:\n{res.stderr[-2000:]}"
        if res.returncode == 1:
            assert str(path) in res.stderr, f"stderr does not name {path}:\n{res.stderr[-2000:]}"
