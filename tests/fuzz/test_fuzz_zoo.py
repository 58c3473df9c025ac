"""Malformed zoo registries (chosen with IOSG_ZOO_REGISTRY): load_registry and 'iosg zoo list' fail with a
message naming the registry file, never a traceback."""

from __future__ import annotations

import contextlib
import io

import pytest
from hypothesis import given

from iosg_cli.zoo.registry import load_registry

from .harness import assert_no_traceback, environ, expect_clean, fresh_dir, fuzz, run_iosg
from .strategies import registry_files

pytestmark = pytest.mark.fuzz


def _registry_folder(folder):
    """Files the valid entries point at: 'shipped: ck' (both layouts), and an empty hub cache."""
    for prefix in ("", "dqn/"):
        (folder / "ck" / prefix).mkdir(parents=True, exist_ok=True)
        for name in ("config.json", "model.safetensors"):
            (folder / "ck" / prefix / name).write_bytes(b"{}")
    (folder / "hf").mkdir()
    return {"HF_HUB_CACHE": str(folder / "hf"), "HF_HOME": str(folder / "hf"), "HF_HUB_OFFLINE": "1"}


@fuzz()
@given(case=registry_files())
def test_load_registry_succeeds_or_names_the_file(fuzz_root, case):
    with fresh_dir(fuzz_root) as folder:
        _registry_folder(folder)
        path = case.write(folder)
        expect_clean(lambda: load_registry(path), [path])


@fuzz()
@given(case=registry_files())
def test_zoo_list_command_in_process(fuzz_root, case):
    """The command's own code (the table is rendered, the hub cache looked at), stdout captured."""
    from iosg_cli.commands.zoo import list_models

    with fresh_dir(fuzz_root) as folder:
        env = _registry_folder(folder)
        path = case.write(folder)
        with environ(IOSG_ZOO_REGISTRY=path, **env), contextlib.redirect_stdout(io.StringIO()):
            expect_clean(list_models, [path])


@fuzz(cli=True)
@given(case=registry_files())
def test_iosg_zoo_list(fuzz_root, case):
    with fresh_dir(fuzz_root) as folder:
        env = _registry_folder(folder)
        path = case.write(folder)
        res = run_iosg(["zoo", "list"], env={"IOSG_ZOO_REGISTRY": str(path), **env})
        assert_no_traceback(res)
        assert res.returncode in (0, 2), f"exit {res.returncode}:\n{res.stderr[-2000:]}"
        if res.returncode == 2:
            assert str(path) in res.stderr, f"stderr does not name {path}:\n{res.stderr[-2000:]}"
