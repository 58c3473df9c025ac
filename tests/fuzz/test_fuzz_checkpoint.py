"""A shipped checkpoint whose config.json is mutated: load_checkpoint loads it or raises an IosgError naming
the checkpoint's files, never another exception."""

from __future__ import annotations

import json
import shutil

import pytest
from hypothesis import given

from iosg_cli.models.checkpoint import load_checkpoint
from iosg_cli.paths import shipped_dir

from .harness import expect_clean, fuzz
from .strategies import config_files

pytestmark = pytest.mark.fuzz


def _model_class(kind):
    if kind == "tsn":
        from iosg_cli.models.tsn.modeling_tsn import TSN
        return TSN
    if kind == "iosg-dqn":
        from iosg_cli.models.dqn.modeling_dqn import DQNModel
        return DQNModel
    from iosg_cli.models.coordinator.modeling_coordinator import CoordinatorModel
    return CoordinatorModel


ZOO = shipped_dir("zoo", "shipped_zoo", "registry.yaml")
CHECKPOINTS = {"tsn": "tsn-default", "iosg-dqn": "coordination-default/dqn",
               "iosg-coordinator": "coordination-default/coordinator"}
BASE_CONFIGS = {kind: json.loads((ZOO / sub / "config.json").read_text()) for kind, sub in CHECKPOINTS.items()}


@pytest.fixture(scope="module")
def checkpoint_copies(fuzz_root):
    """A copy of each shipped checkpoint folder (config.json is rewritten by every example)."""
    copies = {}
    for kind, sub in CHECKPOINTS.items():
        folder = fuzz_root / "checkpoints" / kind
        shutil.copytree(ZOO / sub, folder)
        copies[kind] = folder
    return copies


def _check(folder, kind, data):
    (folder / "config.json").write_bytes(data)
    expect_clean(lambda: load_checkpoint(folder, kind, _model_class(kind)), [folder])


@fuzz()
@given(data=config_files(BASE_CONFIGS["tsn"]))
def test_tsn_config_json(checkpoint_copies, data):
    _check(checkpoint_copies["tsn"], "tsn", data)


@fuzz()
@given(data=config_files(BASE_CONFIGS["iosg-dqn"]))
def test_dqn_config_json(checkpoint_copies, data):
    _check(checkpoint_copies["iosg-dqn"], "iosg-dqn", data)


@fuzz()
@given(data=config_files(BASE_CONFIGS["iosg-coordinator"]))
def test_coordinator_config_json(checkpoint_copies, data):
    _check(checkpoint_copies["iosg-coordinator"], "iosg-coordinator", data)
