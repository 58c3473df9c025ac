"""The zoo against a local hub server: pull, cache, offline, tampered bytes, 404, dropped connections."""

import json
import os
import re
import subprocess
import sys

import pytest
import torch
import yaml

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from hub_server import Hub  # noqa: E402

from iosg_cli.errors import IosgError  # noqa: E402
from iosg_cli.models.tsn import TSN, load_tsn, save_tsn  # noqa: E402
from iosg_cli.zoo.registry import load_registry  # noqa: E402
from iosg_cli.zoo.resolve import sha256_file  # noqa: E402


@pytest.fixture
def published(tmp_path):
    """A small TSN 'published' on a local hub, and a registry that points at it."""
    folder = save_tsn(TSN(width=8), tmp_path / "published")
    files = {f: (folder / f).read_bytes() for f in ("config.json", "model.safetensors")}
    hub = Hub({("iosg-test/tsn", f): data for f, data in files.items()})
    registry = tmp_path / "registry.yaml"
    registry.write_text(yaml.safe_dump({"models": [{
        "name": "test-tsn", "kind": "tsn", "description": "tiny", "license": "MIT", "command": "test",
        "hub": {"repo_id": "iosg-test/tsn", "revision": "main"},
        "files": [{"path": f, "sha256": sha256_file(folder / f)} for f in files]},
        {"name": "missing-tsn", "kind": "tsn", "description": "not on the server", "license": "MIT", "command": "x",
         "hub": {"repo_id": "iosg-test/nothing", "revision": "main"},
         "files": [{"path": f, "sha256": sha256_file(folder / f)} for f in files]}]}))
    env = {**os.environ, "HF_ENDPOINT": hub.url, "HF_HOME": str(tmp_path / "hf"), "IOSG_ZOO_REGISTRY": str(registry),
           "HF_HUB_DISABLE_TELEMETRY": "1"}
    env.pop("HF_HUB_OFFLINE", None)
    yield hub, env, folder, tmp_path
    hub.close()


def iosg(env, *args):
    return subprocess.run([sys.executable, "-m", "iosg_cli", *args], capture_output=True, text=True, env=env)


def load_in_subprocess(env, spec):
    code = f"from iosg_cli.models.tsn import load_tsn; m = load_tsn({spec!r}); print(m.config.width)"
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)


def test_pull_caches_then_hits_the_cache_and_works_offline(published):
    hub, env, folder, tmp = published
    res = iosg(env, "zoo", "pull", "test-tsn")
    assert res.returncode == 0, res.stderr
    assert "verified (downloaded)" in res.stdout
    fetched = [r for r in hub.resolve_requests() if r[0] == "GET"]
    assert {r[1].rsplit("/", 1)[1] for r in fetched} == {"config.json", "model.safetensors"}
    snapshots = list((tmp / "hf" / "hub" / "models--iosg-test--tsn" / "snapshots").iterdir())
    assert len(snapshots) == 1 and (snapshots[0] / "model.safetensors").exists()
    count = len(hub.resolve_requests())
    res = iosg(env, "zoo", "pull", "test-tsn")
    assert res.returncode == 0 and "verified (hub cache)" in res.stdout
    assert len(hub.resolve_requests()) == count                 # no request at all
    offline = {**env, "HF_HUB_OFFLINE": "1"}
    res = load_in_subprocess(offline, "zoo:test-tsn")
    assert res.returncode == 0 and res.stdout.strip() == "8", res.stderr
    assert len(hub.resolve_requests()) == count
    res = iosg(offline, "zoo", "verify")
    assert res.returncode == 0 and "MISMATCH" not in res.stdout and "cache" in res.stdout


def test_offline_with_nothing_cached_says_what_to_pull(published):
    hub, env, _, _ = published
    res = load_in_subprocess({**env, "HF_HUB_OFFLINE": "1"}, "zoo:test-tsn")
    assert res.returncode != 0
    assert "HF_HUB_OFFLINE" in res.stderr and "iosg zoo pull test-tsn" in res.stderr
    assert hub.resolve_requests() == []


def test_altered_bytes_are_refused_and_not_cached(published):
    hub, env, _, tmp = published
    hub.alter.add(("iosg-test/tsn", "model.safetensors"))
    res = iosg(env, "zoo", "pull", "test-tsn")
    assert res.returncode == 2
    assert "sha256" in res.stderr and "refused and not kept" in res.stderr
    snap = tmp / "hf" / "hub" / "models--iosg-test--tsn" / "snapshots"
    assert not list(snap.rglob("model.safetensors"))              # the cache holds no bad copy
    blobs = tmp / "hf" / "hub" / "models--iosg-test--tsn" / "blobs"
    assert not any(b.stat().st_size > 10000 for b in blobs.iterdir())   # only config.json's small blob stays
    hub.alter.clear()
    res = iosg(env, "zoo", "pull", "test-tsn")                    # a later good pull works
    assert res.returncode == 0, res.stderr


def test_404_and_dropped_connection_give_clear_errors(published):
    hub, env, _, tmp = published
    res = iosg(env, "zoo", "pull", "missing-tsn")
    assert res.returncode == 2
    assert "could not download" in res.stderr and "iosg-test/nothing" in res.stderr and "fix:" in res.stderr
    hub.drop.add(("iosg-test/tsn", "model.safetensors"))
    res = iosg(env, "zoo", "pull", "test-tsn")
    assert res.returncode == 2
    assert "could not download model.safetensors" in res.stderr and "fix:" in res.stderr
    assert not list((tmp / "hf" / "hub" / "models--iosg-test--tsn" / "snapshots").rglob("model.safetensors"))


def test_tampered_shipped_file_is_not_loaded(tmp_path):
    folder = save_tsn(TSN(width=8), tmp_path / "shipped")
    registry = tmp_path / "registry.yaml"
    registry.write_text(yaml.safe_dump({"models": [{
        "name": "local", "kind": "tsn", "description": "d", "license": "MIT", "command": "c", "shipped": "shipped",
        "files": [{"path": f, "sha256": sha256_file(folder / f)} for f in ("config.json", "model.safetensors")]}]}))
    os.environ["IOSG_ZOO_REGISTRY"] = str(registry)
    try:
        assert load_tsn("zoo:local").config.width == 8
        data = bytearray((folder / "model.safetensors").read_bytes())
        data[-1] ^= 1
        (folder / "model.safetensors").write_bytes(bytes(data))
        with pytest.raises(IosgError, match="changed or corrupted"):
            load_tsn("zoo:local")
        with pytest.raises(IosgError, match="no zoo entry named 'locl'"):
            load_tsn("zoo:locl")
    finally:
        del os.environ["IOSG_ZOO_REGISTRY"]


@pytest.mark.parametrize("edit, message", [
    ({"colour": 1}, "unknown field 'colour'"),
    ({"kind": "detector"}, "unknown kind"),
    ({"files": [{"path": "config.json", "sha256": "abc"}]}, "not a sha256"),
    ({"files": [{"path": "config.json", "sha256": "0" * 64}, {"path": "model.bin", "sha256": "0" * 64}]}, "pickle"),
    ({"hub": None, "shipped": None}, "neither where it is shipped"),
    ({"license": ""}, "missing 'license'"),
])
def test_registry_validation(tmp_path, edit, message):
    entry = {"name": "x", "kind": "tsn", "description": "d", "license": "MIT", "command": "c",
             "hub": {"repo_id": "a/b"},
             "files": [{"path": "config.json", "sha256": "0" * 64}, {"path": "model.safetensors", "sha256": "1" * 64}]}
    entry.update(edit)
    entry = {k: v for k, v in entry.items() if v is not None}
    path = tmp_path / "registry.yaml"
    path.write_text(yaml.safe_dump({"models": [entry]}))
    with pytest.raises(IosgError, match=message) as info:
        load_registry(path)
    assert str(path) in str(info.value) and "fix:" in str(info.value)


def test_shipped_registry_is_valid_and_verified():
    entries = load_registry()
    assert "tsn-default" in entries and entries["tsn-default"].shipped.is_dir()
    res = subprocess.run([sys.executable, "-m", "iosg_cli", "zoo", "verify"], capture_output=True, text=True)
    assert res.returncode == 0 and "tsn-default" in res.stdout


def _training_run(folder):
    from iosg_cli.train.checkpoints import save_run_checkpoint

    torch.manual_seed(0)
    model = TSN(width=8).eval()
    opt = torch.optim.Adam(model.parameters())
    save_run_checkpoint(folder, 7, lambda f: save_tsn(model, f), opt,
                        {"step": 7, "history": [{"step": 7, "loss": 0.5, "val": 0.9}], "numpy_rng": {}})
    (folder / "run.json").write_text(json.dumps({"data": "DATA", "train": {"seed": 3}}))
    return model


def test_export_then_load_gives_identical_outputs(tmp_path):
    run = tmp_path / "run"
    model = _training_run(run)
    out = tmp_path / "export"
    res = subprocess.run([sys.executable, "-m", "iosg_cli", "zoo", "export", str(run), "--name", "my-tsn",
                          "--out", str(out)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert {p.name for p in out.iterdir()} == {"config.json", "model.safetensors", "README.md", "registry-entry.yaml"}
    snippet = yaml.safe_load((out / "registry-entry.yaml").read_text())["models"][0]
    assert snippet["files"][1]["sha256"] == sha256_file(out / "model.safetensors")
    assert "--seed 3" in snippet["command"] and snippet["metrics"]["validation_5way"] == 0.9
    loaded = load_tsn(out)
    x = torch.rand(4, 4, 32, 32)
    with torch.no_grad():
        assert torch.equal(model.embed(x), loaded.embed(x))
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []     # no temporary folder left


def _tree(folder):
    return {str(p.relative_to(folder)): p.read_bytes() if p.is_file() else None for p in sorted(folder.rglob("*"))}


def test_export_never_deletes_what_it_did_not_write(tmp_path):
    from iosg_cli.zoo.export import export_run

    run = tmp_path / "work" / "run"
    _training_run(run)
    (tmp_path / "work" / "notes.txt").write_text("mine")
    unrelated = tmp_path / "photos"
    unrelated.mkdir()
    (unrelated / "cat.jpg").write_bytes(b"\xff\xd8 a cat")
    before = _tree(tmp_path)
    for target, force, message in [
        (unrelated, False, "exists and is not empty"),
        (unrelated, True, "is not a previous export (it holds cat.jpg)"),
        (run, True, "is or contains the input"),                     # the run itself
        (run.parent, True, "is or contains the input"),              # the run's parent
        (run / "checkpoints", True, "is or contains the input"),     # the checkpoint's parent
        (tmp_path / "work" / "notes.txt", True, "is a file"),
    ]:
        with pytest.raises(IosgError, match=re.escape(message)) as info:
            export_run(run, "x", target, force=force)
        assert "--out" in str(info.value) and "fix:" in str(info.value)
        assert _tree(tmp_path) == before, target                  # nothing deleted, nothing left behind
    ckpt = run / "checkpoints" / "00000007"
    with pytest.raises(IosgError, match="is or contains the input"):
        export_run(ckpt, "x", ckpt, force=True)                   # a checkpoint folder as the input
    assert _tree(tmp_path) == before


def test_export_into_an_empty_folder_and_over_a_previous_export(tmp_path):
    from iosg_cli.zoo.export import export_run

    run = tmp_path / "run"
    _training_run(run)
    out = tmp_path / "export"
    out.mkdir()
    export_run(run, "first", out)                                  # an empty folder is fine
    assert yaml.safe_load((out / "registry-entry.yaml").read_text())["models"][0]["name"] == "first"
    with pytest.raises(IosgError, match="add --force"):
        export_run(run, "second", out)
    export_run(run, "second", out, force=True)                     # a previous export is replaced
    assert yaml.safe_load((out / "registry-entry.yaml").read_text())["models"][0]["name"] == "second"
    (out / "extra.txt").write_text("added by hand")                # no longer only what the export wrote
    with pytest.raises(IosgError, match="not a previous export"):
        export_run(run, "third", out, force=True)
    assert (out / "extra.txt").read_text() == "added by hand"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["export", "run"]


def test_export_refusals_through_the_cli(tmp_path):
    run = tmp_path / "run"
    _training_run(run)
    res = subprocess.run([sys.executable, "-m", "iosg_cli", "zoo", "export", str(run), "--name", "n",
                          "--out", str(tmp_path), "--force"], capture_output=True, text=True)   # the run's parent
    assert res.returncode == 2 and "is or contains the input" in res.stderr and "Traceback" not in res.stderr
    assert "wrote" not in res.stdout
    assert (run / "run.json").is_file() and (run / "checkpoints" / "last").is_file()
