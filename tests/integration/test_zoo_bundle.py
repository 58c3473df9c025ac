"""Publishing train-dqn bundles: export (no trainer files), zoo loading, hub pull of sub-path files, refusals."""

import json
import os
import re
import subprocess
import sys
from dataclasses import replace

import pytest
import torch
import yaml

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from hub_server import Hub  # noqa: E402

from iosg_cli.errors import IosgError  # noqa: E402
from iosg_cli.models.coordinator import CoordinatorModel, save_coordinator  # noqa: E402
from iosg_cli.models.dqn import DQNModel, save_dqn  # noqa: E402
from iosg_cli.train.dqn_config import config_from_dict, load_config  # noqa: E402
from iosg_cli.zoo.export import export_run  # noqa: E402
from iosg_cli.zoo.registry import load_registry  # noqa: E402
from iosg_cli.zoo.resolve import sha256_file  # noqa: E402

BUNDLE = {"dqn/config.json", "dqn/model.safetensors", "coordinator/config.json", "coordinator/model.safetensors",
          "gti-coordinator/config.json", "gti-coordinator/model.safetensors"}
PNG = b"\x89PNG\r\n\x1a\n curves of the run"


def make_run(run, iteration=12, coordinators=("iosg", "gti"), config=None, seed=0, summary_iteration=12):
    """A train-dqn run folder as the trainer leaves it (real models, trainer files), without training."""
    torch.manual_seed(seed)
    ckpt = run / "checkpoints" / f"{iteration:08d}"
    models = {"dqn": save_dqn(DQNModel(width=4, num_rotations=8, rotate_stride=4), ckpt / "dqn")}
    for variant in coordinators:
        part = "coordinator" if variant == "iosg" else "gti-coordinator"
        save_coordinator(CoordinatorModel(variant=variant), ckpt / part)
        (ckpt / f"optimizer_{variant}.safetensors").write_bytes(b"optimiser tensors")
        models[part] = ckpt / part
    for name in ("target_dqn.safetensors", "optimizer.safetensors", "replay.npz"):
        (ckpt / name).write_bytes(b"trainer file " + name.encode())
    (ckpt / "trainer_state.json").write_text(json.dumps({"iteration": iteration, "episode": 2}))
    (ckpt / "train_config.json").write_text(json.dumps((config or load_config()).to_dict()))
    (run / "checkpoints" / "last").write_text(f"{iteration:08d}\n")
    (run / "iosg-run.json").write_text(json.dumps({"kind": "train-dqn", "seed": seed,
                                                   "config": (config or load_config()).to_dict()}))
    (run / "summary.json").write_text(json.dumps({
        "iterations": summary_iteration, "episodes": 2, "stage": "stage1-3", "finished": False, "grasps": 7,
        "target_grasp_rate_last_200": 3 / 7, "coordinator_accuracy_last_200": None,
        "median_iteration_seconds": 1.25, "wall_hours": 0.004}))
    (run / "coordinator").mkdir()
    (run / "coordinator" / "part-00000.npz").write_bytes(b"recorded grasps")
    (run / "log.csv").write_text("iteration\n1\n")
    return ckpt, models


def files_under(folder):
    return {str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file()}


def _tree(folder):
    return {str(p.relative_to(folder)): p.read_bytes() if p.is_file() else None for p in sorted(folder.rglob("*"))}


def iosg(env, *args):
    return subprocess.run([sys.executable, "-m", "iosg_cli", *args], capture_output=True, text=True, env=env)


def same_weights(a, b):
    return a.state_dict().keys() == b.state_dict().keys() and all(
        torch.equal(a.state_dict()[k], b.state_dict()[k]) for k in a.state_dict())


def test_export_of_a_run_holds_only_the_bundle_and_loads_from_the_zoo(tmp_path, monkeypatch):
    from iosg_cli.models.checkpoint import load_checkpoint
    from iosg_cli.policy.coordinator import load_bundle

    run = tmp_path / "run"
    ckpt, models = make_run(run)
    (run / "curves.png").write_bytes(PNG)
    out = tmp_path / "zoo" / "my-bundle"
    before = _tree(run)
    res = iosg(dict(os.environ), "zoo", "export", str(run), "--name", "my-bundle", "--out", str(out))
    assert res.returncode == 0, res.stderr
    assert _tree(run) == before                                               # the run is left as it was
    assert files_under(out) == BUNDLE | {"curves.png", "README.md", "registry-entry.yaml"}   # no trainer files
    assert (out / "curves.png").read_bytes() == PNG
    for f in BUNDLE:
        assert (out / f).read_bytes() == (ckpt / f).read_bytes(), f
    entry = yaml.safe_load((out / "registry-entry.yaml").read_text())["models"][0]
    assert entry["kind"] == "bundle" and entry["name"] == "my-bundle"
    assert {f["path"]: f["sha256"] for f in entry["files"]} == {f: sha256_file(out / f) for f in BUNDLE}
    assert entry["command"] == "iosg train-dqn --run RUN --seed 0"            # the shipped config: no --config
    assert entry["metrics"]["iteration"] == 12 and entry["metrics"]["grasps"] == 7
    assert entry["metrics"]["target_grasp_rate_last_200"] == round(3 / 7, 4)
    assert "coordinator_accuracy_last_200" not in entry["metrics"]            # None in the summary: left out
    card = (out / "README.md").read_text()
    assert "iosg train-dqn --run RUN --seed 0\n" in card and "iteration 12 of" in card
    assert "iosg eval coordination --policy iosg-coordinator --model zoo:my-bundle" in card
    assert "iosg eval coordination --policy gti-coordinator --model zoo:my-bundle" in card
    assert "![training curves](curves.png)" in card and "- grasps: 7" in card
    assert [p.name for p in out.parent.iterdir()] == ["my-bundle"]            # no temporary folder left

    registry = tmp_path / "zoo" / "registry.yaml"
    shipped = {k: v for k, v in entry.items() if k != "hub"} | {"shipped": "my-bundle"}
    registry.write_text(yaml.safe_dump({"models": [shipped]}))
    monkeypatch.setenv("IOSG_ZOO_REGISTRY", str(registry))
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    assert load_registry()["my-bundle"].kind == "bundle"
    dqn, coord = load_bundle("zoo:my-bundle")
    assert same_weights(dqn, load_checkpoint(models["dqn"], "iosg-dqn", DQNModel)) and dqn.config.width == 4
    assert coord.config.variant == "iosg"
    assert same_weights(coord, load_checkpoint(models["coordinator"], "iosg-coordinator", CoordinatorModel))
    _, gti = load_bundle("zoo:my-bundle", "gti-coordinator")
    assert gti.config.variant == "gti"
    data = bytearray((out / "coordinator" / "model.safetensors").read_bytes())
    data[-1] ^= 1                                                             # a tampered shipped file
    (out / "coordinator" / "model.safetensors").write_bytes(bytes(data))
    with pytest.raises(IosgError, match=r"sha256 of coordinator/model\.safetensors .*changed or corrupted"):
        load_bundle("zoo:my-bundle")


def test_export_of_a_checkpoint_folder_with_its_own_config(tmp_path):
    config = replace(load_config(), checkpoint_every=40, keep_checkpoints=5)
    run = tmp_path / "run"
    ckpt, _ = make_run(run, iteration=30, coordinators=(), config=config, seed=5, summary_iteration=45)
    out = tmp_path / "export"
    export_run(ckpt, "early-dqn", out)
    assert files_under(out) == {"dqn/config.json", "dqn/model.safetensors", "README.md", "registry-entry.yaml"}
    entry = yaml.safe_load((out / "registry-entry.yaml").read_text())["models"][0]
    assert entry["command"] == "iosg train-dqn --run RUN --seed 5 --config train-config.yaml"
    assert entry["metrics"] == {"iteration": 30}      # summary.json describes iteration 45, not this checkpoint
    card = (out / "README.md").read_text()
    assert "describes iteration 45" in card and "RUN/checkpoints/00000030/" in card
    shown = re.search(r"```yaml\n(.*?)```", card, re.S).group(1)
    assert config_from_dict(yaml.safe_load(shown)).to_dict() == config.to_dict()   # the card's config is the run's
    assert "--policy iosg-coordinator" not in card and "load_bundle('zoo:early-dqn', None)" in card   # DQN only


def test_pull_fetches_sub_path_files_into_the_cache_and_verifies_them(tmp_path):
    run = tmp_path / "run"
    make_run(run)
    out = tmp_path / "export"
    export_run(run, "hub-bundle", out)
    entry = yaml.safe_load((out / "registry-entry.yaml").read_text())["models"][0]
    entry["hub"] = {"repo_id": "iosg-test/bundle", "revision": "main"}
    registry = tmp_path / "registry.yaml"
    registry.write_text(yaml.safe_dump({"models": [entry]}))
    hub = Hub({("iosg-test/bundle", f): (out / f).read_bytes() for f in BUNDLE})
    env = {**os.environ, "HF_ENDPOINT": hub.url, "HF_HOME": str(tmp_path / "hf"), "IOSG_ZOO_REGISTRY": str(registry),
           "HF_HUB_DISABLE_TELEMETRY": "1", "OMP_NUM_THREADS": "1"}
    env.pop("HF_HUB_OFFLINE", None)
    try:
        hub.alter.add(("iosg-test/bundle", "gti-coordinator/model.safetensors"))
        res = iosg(env, "zoo", "pull", "hub-bundle")
        assert res.returncode == 2 and "gti-coordinator/model.safetensors" in res.stderr
        assert "refused and not kept" in res.stderr
        snapshots = tmp_path / "hf" / "hub" / "models--iosg-test--bundle" / "snapshots"
        assert not list(snapshots.rglob("gti-coordinator/model.safetensors"))
        hub.alter.clear()
        res = iosg(env, "zoo", "pull", "hub-bundle")
        assert res.returncode == 0, res.stderr
        assert "6 file(s) verified (downloaded)" in res.stdout
        fetched = {re.sub(r"^.*/resolve/main/", "", r[1]) for r in hub.resolve_requests() if r[0] == "GET"}
        assert fetched == BUNDLE
        (snapshot,) = snapshots.iterdir()
        assert {f: sha256_file(snapshot / f) for f in BUNDLE} == {f["path"]: f["sha256"] for f in entry["files"]}
        count = len(hub.resolve_requests())
        offline = {**env, "HF_HUB_OFFLINE": "1"}
        code = ("from iosg_cli.policy.coordinator import load_bundle, resolve_bundle; "
                "d, c = load_bundle('zoo:hub-bundle', 'gti-coordinator'); "
                "print(resolve_bundle('zoo:hub-bundle'), d.config.num_rotations, c.config.variant)")
        res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=offline)
        assert res.returncode == 0, res.stderr
        assert res.stdout.split() == [str(snapshot), "8", "gti"]                  # the snapshot is the bundle folder
        assert len(hub.resolve_requests()) == count                              # from the cache, no request
    finally:
        hub.close()


def test_a_broken_sub_checkpoint_is_refused_and_nothing_is_written(tmp_path):
    run = tmp_path / "run"
    ckpt, _ = make_run(run)
    weights = ckpt / "dqn" / "model.safetensors"
    weights.write_bytes(weights.read_bytes()[: weights.stat().st_size // 2])   # truncated
    before = _tree(tmp_path)
    out = tmp_path / "export"
    res = iosg(dict(os.environ), "zoo", "export", str(run), "--name", "broken", "--out", str(out))
    assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
    assert str(weights) in res.stderr.replace("\n", "") and "corrupted or truncated" in res.stderr
    assert "fix:" in res.stderr and "wrote" not in res.stdout
    assert _tree(tmp_path) == before                                          # no export, no temporary folder

    run2 = tmp_path / "run2"
    ckpt2, _ = make_run(run2)
    save_coordinator(CoordinatorModel(variant="gti"), ckpt2 / "coordinator")   # the wrong variant in coordinator/
    with pytest.raises(IosgError, match="holds a 'gti' coordinator, expected 'iosg'"):
        export_run(run2, "x", out)
    save_coordinator(CoordinatorModel(variant="iosg"), ckpt2 / "coordinator")
    (run2 / "iosg-run.json").unlink()
    with pytest.raises(IosgError, match="no iosg-run.json") as info:
        export_run(run2, "x", out)
    assert "fix:" in str(info.value)
    with pytest.raises(IosgError, match="bad name") as info:
        export_run(run, "My Bundle", out)
    assert "--name" in str(info.value)
    assert not out.exists()


def test_force_replaces_only_a_previous_bundle_export(tmp_path):
    run = tmp_path / "run"
    make_run(run)
    out = tmp_path / "export"
    export_run(run, "first", out)
    with pytest.raises(IosgError, match="add --force"):
        export_run(run, "second", out)
    export_run(run, "second", out, force=True)
    assert yaml.safe_load((out / "registry-entry.yaml").read_text())["models"][0]["name"] == "second"
    (out / "dqn" / "notes.txt").write_text("added by hand")                  # no longer only what the export wrote
    with pytest.raises(IosgError, match="not a previous export"):
        export_run(run, "third", out, force=True)
    assert (out / "dqn" / "notes.txt").read_text() == "added by hand"
    with pytest.raises(IosgError, match="is or contains the input"):
        export_run(run, "x", run / "checkpoints", force=True)


@pytest.mark.parametrize("files, message", [
    (["coordinator/config.json", "coordinator/model.safetensors"], "a bundle needs dqn/config.json"),
    (["dqn/config.json", "dqn/model.safetensors", "../outside.json"], "bad file path"),
])
def test_bundle_registry_entries_are_validated(tmp_path, files, message):
    path = tmp_path / "registry.yaml"
    entry = {"name": "b", "kind": "bundle", "description": "d", "license": "MIT", "command": "c",
             "hub": {"repo_id": "a/b"}, "files": [{"path": f, "sha256": "0" * 64} for f in files]}
    path.write_text(yaml.safe_dump({"models": [entry]}))
    with pytest.raises(IosgError, match=message) as info:
        load_registry(path)
    assert str(path) in str(info.value) and "fix:" in str(info.value)
    entry["files"] = [{"path": f, "sha256": "0" * 64} for f in sorted(BUNDLE)]    # no top-level config.json needed
    path.write_text(yaml.safe_dump({"models": [entry]}))
    assert load_registry(path)["b"].kind == "bundle"


def test_retrained_coordinators_replace_the_runs_own_in_the_bundle(tmp_path):
    from iosg_cli.models.checkpoint import load_checkpoint

    run = tmp_path / "run"
    make_run(run)
    retrained = tmp_path / "classifiers"
    torch.manual_seed(5)
    for variant, part in (("iosg", "coordinator"), ("gti", "gti-coordinator")):
        save_coordinator(CoordinatorModel(variant=variant, tau=0.73), retrained / part)
    (retrained / "metrics.json").write_text(json.dumps({
        "command": "train-classifiers", "grasps": 1200, "train_config": {"seed": 0},
        "results": {"iosg": {"val_auc": 0.81, "tau": 0.73}, "gti": {"val_auc": 0.7, "tau": 0.6}}}))
    out = export_run(run, "coord", tmp_path / "out", coordinators=retrained)
    for part in ("coordinator", "gti-coordinator"):
        assert (out / part / "model.safetensors").read_bytes() == (retrained / part / "model.safetensors").read_bytes()
    assert load_checkpoint(out / "coordinator", "iosg-coordinator", CoordinatorModel).config.tau == 0.73
    entry = yaml.safe_load((out / "registry-entry.yaml").read_text())["models"][0]
    assert "train-classifiers" in entry["command"] and entry["metrics"]["iosg_coordinator_tau"] == 0.73
    (retrained / "metrics.json").write_text(json.dumps({"command": "train-tsn"}))
    with pytest.raises(IosgError, match="not a train-classifiers output"):
        export_run(run, "coord", tmp_path / "out2", coordinators=retrained)
    assert not (tmp_path / "out2").exists()
