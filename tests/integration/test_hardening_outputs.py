"""Bad registries, shipped pulls, output paths, eval records, file modes and [bracketed] text, through the real CLI."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from iosg_cli.errors import IosgError
from iosg_cli.models.tsn import TSN, save_tsn
from iosg_cli.scene.shipped import shipped_root
from iosg_cli.zoo.registry import load_registry
from iosg_cli.zoo.resolve import sha256_file

SCENE = str(shipped_root() / "coordination" / "coordination-04.yaml")
FILES = ("config.json", "model.safetensors")


def iosg(*args, env=None):
    return subprocess.run([sys.executable, "-m", "iosg_cli", *args], capture_output=True, text=True,
                          env={**os.environ, **(env or {})})


def refused(res, *words):
    """A clear refusal: exit 2, one message with the words and a fix, no traceback, nothing written."""
    assert res.returncode == 2, res.stdout + res.stderr
    assert "Traceback" not in res.stderr and "fix:" in res.stderr, res.stderr
    for word in words:
        assert word in res.stderr, (word, res.stderr)
    assert "wrote" not in res.stdout


def tree(folder):
    return {str(p.relative_to(folder)): p.read_bytes() if p.is_file() else None for p in sorted(folder.rglob("*"))}


@pytest.fixture
def umask022():
    old = os.umask(0o022)
    yield
    os.umask(old)


def _entry(**edit):
    entry = {"name": "x", "kind": "tsn", "description": "d", "license": "MIT", "command": "c",
             "hub": {"repo_id": "a/b"}, "files": [{"path": f, "sha256": str(k) * 64} for k, f in enumerate(FILES)]}
    entry.update(edit)
    return entry


def _shipped_registry(folder: Path, description="tiny") -> Path:
    """A registry beside a shipped TSN folder ``folder/shipped``."""
    model = save_tsn(TSN(width=8), folder / "shipped")
    registry = folder / "registry.yaml"
    registry.write_text(yaml.safe_dump({"models": [{
        "name": "local", "kind": "tsn", "description": description, "license": "MIT", "command": "c",
        "shipped": "shipped", "files": [{"path": f, "sha256": sha256_file(model / f)} for f in FILES]}]}))
    return registry


def _training_run(folder: Path) -> Path:
    from iosg_cli.train.checkpoints import save_run_checkpoint

    model = TSN(width=8).eval()
    save_run_checkpoint(folder, 7, lambda f: save_tsn(model, f), torch.optim.Adam(model.parameters()),
                        {"step": 7, "history": [{"step": 7, "loss": 0.5}], "numpy_rng": {}})
    (folder / "run.json").write_text(json.dumps({"data": "DATA", "train": {"seed": 1}}))
    return folder


# ------------------------------------------------------------------ 1. the zoo registry
@pytest.mark.parametrize("entry, field, words", [
    (_entry(files=5), "models[0].files", "files must be a list"),
    (_entry(files=[{"path": "../config.json", "sha256": "0" * 64}, {"path": FILES[1], "sha256": "1" * 64}]),
     "models[0].files[0].path", "must stay inside the entry's folder"),
    (_entry(files=[{"path": "/etc/config.json", "sha256": "0" * 64}, {"path": FILES[1], "sha256": "1" * 64}]),
     "models[0].files[0].path", "must stay inside the entry's folder"),
    (_entry(files=[{"path": 5, "sha256": "0" * 64}, {"path": FILES[1], "sha256": "1" * 64}]),
     "models[0].files[0].path", "bad file path 5"),
    (_entry(hub={"repo_id": "a/b", "subfolder": "../other"}), "models[0].hub.subfolder", "must stay inside the repo"),
])
def test_a_bad_registry_entry_names_the_file_the_field_and_a_fix(tmp_path, entry, field, words):
    path = tmp_path / "registry.yaml"
    path.write_text(yaml.safe_dump({"models": [entry]}))
    with pytest.raises(IosgError, match=words) as info:
        load_registry(path)
    assert f"{path}: {field}:" in str(info.value) and info.value.fix


def test_a_shipped_file_linking_outside_its_folder_is_refused(tmp_path):
    registry = _shipped_registry(tmp_path)
    secret = tmp_path / "elsewhere.json"
    secret.write_text("{}")
    (tmp_path / "shipped" / "config.json").unlink()
    (tmp_path / "shipped" / "config.json").symlink_to(secret)
    with pytest.raises(IosgError, match="leads outside the entry's folder") as info:
        load_registry(registry)
    assert "models[0].files[0].path" in str(info.value)


@pytest.mark.parametrize("content, words", [
    (b"models:\n  - name: x\n    description: caf\xe9\n", ["is not UTF-8", "saved as UTF-8"]),
    (yaml.safe_dump({"models": [_entry(files=5)]}).encode(), ["models[0].files", "files must be a list"]),
])
def test_every_zoo_command_refuses_a_bad_registry_cleanly(tmp_path, content, words):
    registry = tmp_path / "registry.yaml"
    registry.write_bytes(content)
    for command in (["list"], ["info", "x"], ["pull", "x"], ["verify"]):
        res = iosg("zoo", *command, env={"IOSG_ZOO_REGISTRY": str(registry), "HF_HUB_OFFLINE": "1"})
        refused(res, str(registry), *words)


# ------------------------------------------------------------------ 2. pulling a shipped model
def test_pull_of_a_shipped_model_verifies_it_and_copies_nothing(tmp_path):
    res = iosg("zoo", "pull", "tsn-default", env={"HF_HOME": str(tmp_path / "hf"), "HF_HUB_OFFLINE": "1"})
    assert res.returncode == 0, res.stderr
    assert "shipped with iosg, 2 file(s) verified (shipped)" in res.stdout and "nothing to download" in res.stdout
    assert not (tmp_path / "hf").exists()                              # nothing copied or fetched
    res = iosg("zoo", "verify")
    assert res.returncode == 0 and "tsn-default" in res.stdout and "shipped" in res.stdout


def test_pull_and_verify_agree_on_a_tampered_shipped_file(tmp_path):
    registry = _shipped_registry(tmp_path)
    env = {"IOSG_ZOO_REGISTRY": str(registry), "HF_HOME": str(tmp_path / "hf")}
    assert "verified (shipped)" in iosg("zoo", "pull", "local", env=env).stdout
    refused(iosg("zoo", "pull", "local", "--revision", "v2", env=env), "--revision", "has no hub copy")
    weights = tmp_path / "shipped" / "model.safetensors"
    weights.write_bytes(weights.read_bytes()[:-1] + b"\0")
    refused(iosg("zoo", "pull", "local", env=env), "changed or corrupted", "reinstall iosg")
    res = iosg("zoo", "verify", env=env)
    assert res.returncode == 1 and "MISMATCH" in res.stdout
    assert not (tmp_path / "hf").exists()


# ------------------------------------------------------------------ 3. a file where a folder is expected
COMMANDS = {
    "gen-data": (["gen-data", "--limit", "1", "--out"], "--out"),
    "train-tsn": (["train-tsn", "--data", "NOWHERE", "--run"], "--run"),
    "tsn-ablation": (["tsn-ablation", "--data", "NOWHERE", "--out-dir"], "--out-dir"),
    "train-dqn": (["train-dqn", "--iterations", "1", "--run"], "--run"),
    "train-classifiers": (["train-classifiers", "--data", "EMPTY", "--out"], "--out"),
    "zoo export": (["zoo", "export", "RUN", "--name", "n", "--out"], "--out"),
    "eval --record": (["eval", SCENE, "--policy", "random", "--trials", "1", "--out", "R", "--record"], "--record"),
}


@pytest.mark.parametrize("name, where", [(name, "FILE/sub") for name in sorted(COMMANDS)] + [
    (name, "FILE") for name in ("gen-data", "train-tsn", "tsn-ablation", "train-dqn", "eval --record")])
def test_a_file_where_a_folder_is_expected_is_refused_before_any_work(tmp_path, name, where):
    work = tmp_path / "work"
    work.mkdir()
    (work / "empty").mkdir()
    _training_run(work / "run")
    blocker = work / "FILE"
    blocker.write_text("keep me")
    before = tree(tmp_path)
    args, option = COMMANDS[name]
    names = {"NOWHERE": str(tmp_path / "nowhere"), "EMPTY": str(work / "empty"), "RUN": str(work / "run"),
             "R": str(tmp_path / "r.json")}
    res = iosg(*[names.get(a, a) for a in args], str(work / where))
    refused(res, option, "is a file" if where == "FILE" else "FILE is a file, not a folder")
    assert tree(tmp_path) == before                              # the file kept, nothing made (no stray folder)


def test_an_export_that_cannot_start_leaves_no_folder_behind(tmp_path):
    run = _training_run(tmp_path / "run")
    before = tree(tmp_path)
    res = iosg("zoo", "export", str(run), "--name", "n", "--out", str(tmp_path / "new" / ("e" * 250)))
    refused(res, "--out", "File name too long", "shorter folder name")
    assert tree(tmp_path) == before                     # not even the parent folder it would have made


# ------------------------------------------------------------------ 4. eval --record folders
def _eval(*args):
    return iosg("eval", *args, "--policy", "random", "--trials", "1", "--max-motions", "1")


def test_a_record_folder_holds_one_run_and_is_never_mixed_or_foreign(tmp_path, umask022):
    base = tmp_path / "[draft]"
    record, out = base / "rec", base / "r.json"
    res = _eval(SCENE, "--out", str(out), "--record", str(record))
    assert res.returncode == 0, res.stderr
    assert f"wrote {out}, step pictures under {record}" in res.stdout          # 6. [draft] is printed
    assert json.loads((record / "iosg-record.json").read_text())["scenes"] == ["coordination-04"]
    pngs = sorted(record.rglob("step_*.png"))
    assert pngs and all(p.stat().st_mode & 0o777 == 0o644 for p in pngs)      # 5. ordinary modes
    assert record.stat().st_mode & 0o777 == 0o755
    assert sorted(p.name for p in base.iterdir()) == ["r.json", "rec"]         # no temporary folder left
    first = tree(record)
    refused(_eval("coordination-02", "--out", str(out), "--record", str(record)), "--record", "not empty",
            "add --force")
    assert tree(record) == first
    res = _eval("coordination-02", "--out", str(out), "--record", str(record), "--force")
    assert res.returncode == 0, res.stderr
    assert {p.relative_to(record).parts[0] for p in record.rglob("*.png")} == {"coordination-02"}   # old ones gone
    foreign = base / "photos"                     # 4. a folder eval did not write, even shaped like a record
    (foreign / "coordination-04" / "trial_000").mkdir(parents=True)
    (foreign / "coordination-04" / "trial_000" / "step_00.png").write_bytes(b"mine")
    before = tree(foreign)
    refused(_eval(SCENE, "--out", str(out), "--record", str(foreign), "--force"), "--record",
            "not a previous eval record")
    assert tree(foreign) == before
    refused(_eval(SCENE, "--out", str(record / "r.json"), "--record", str(record)), "inside the record folder")


def test_an_interrupted_eval_leaves_no_step_pictures(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    proc = subprocess.Popen([sys.executable, "-m", "iosg_cli", "eval", SCENE, "--policy", "random", "--trials", "20",
                             "--out", str(run / "r.json"), "--record", str(run / "rec")],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while not list(run.glob(".rec.record-*/*/trial_*/step_*.png")):     # pictures are being written
            assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read()
            time.sleep(0.1)
        proc.send_signal(signal.SIGTERM)
        stderr = proc.communicate(timeout=60)[1]
    finally:
        proc.kill()
    assert proc.returncode == 143 and "nor step pictures" in stderr and "Traceback" not in stderr, stderr
    assert list(run.iterdir()) == []                                      # no record, no temporary folder


# ------------------------------------------------------------------ 5. file modes
def test_checkpoints_and_exports_get_ordinary_modes_and_replaced_files_keep_theirs(tmp_path, umask022):
    from iosg_cli.fileio import atomic_writer
    from iosg_cli.train.replay import PrioritizedReplay

    run = _training_run(tmp_path / "run")
    ckpt = run / "checkpoints" / "00000007"
    assert ckpt.stat().st_mode & 0o777 == 0o755                                 # not mkdtemp's 0700
    assert {p.name: p.stat().st_mode & 0o777 for p in ckpt.iterdir()} == {
        p.name: 0o644 for p in ckpt.iterdir()}                                   # not safetensors' 0600
    out = tmp_path / "[draft]" / "export"
    res = iosg("zoo", "export", str(run), "--name", "my-tsn", "--out", str(out))
    assert res.returncode == 0, res.stderr
    assert f"wrote {out} (" in res.stdout                                       # 6. [draft] is printed
    assert out.stat().st_mode & 0o777 == 0o755
    assert all(p.stat().st_mode & 0o777 == 0o644 for p in out.iterdir())
    out.chmod(0o750)                                                             # a replaced export keeps its mode
    res = iosg("zoo", "export", str(run), "--name", "my-tsn", "--out", str(out), "--force")
    assert res.returncode == 0 and out.stat().st_mode & 0o777 == 0o750, res.stderr
    replay = PrioritizedReplay(4)
    path = replay.save(tmp_path / "replay.npz")
    assert path.stat().st_mode & 0o777 == 0o644
    path.chmod(0o640)
    replay.save(path)
    assert path.stat().st_mode & 0o777 == 0o640
    with atomic_writer(tmp_path / "a.npz") as handle:
        np.savez(handle, a=np.zeros(2))
    assert (tmp_path / "a.npz").stat().st_mode & 0o777 == 0o644
    assert sorted(p.name for p in tmp_path.iterdir()) == ["[draft]", "a.npz", "replay.npz", "run"]


# ------------------------------------------------------------------ 6. [bracketed] text
def test_bracketed_names_and_paths_are_printed_as_written(tmp_path):
    folder = tmp_path / "[draft]"
    folder.mkdir()
    registry = _shipped_registry(folder, description="a [bold]tiny[/bold] model")
    env = {"IOSG_ZOO_REGISTRY": str(registry), "HF_HOME": str(tmp_path / "hf")}
    res = iosg("zoo", "info", "local", env=env)
    assert res.returncode == 0 and "a [bold]tiny[/bold] model" in res.stdout, res.stdout
    assert f"shipped: {(folder / 'shipped').resolve()}" in res.stdout
    res = iosg("zoo", "pull", "local", env=env)
    assert res.returncode == 0, res.stderr
    assert f"in {(folder / 'shipped').resolve()}; nothing to download" in res.stdout, res.stdout
    res = iosg("zoo", "list", env=env)
    assert res.returncode == 0 and "[bold]tiny[/bold]" in res.stdout, res.stdout


# ------------------------------------------------------------------ 7. fixes name commands, not internals
def test_recorded_grasp_errors_say_which_command_to_run(tmp_path):
    from iosg_cli.train.coordinator_data import CoordinatorRecorder

    run = tmp_path / "run"
    (run / "coordinator").mkdir(parents=True)
    part = run / "coordinator" / "part-00000009.npz"
    np.savez(part, features=np.zeros((3, 4), np.float32), crops=np.zeros((3, 8, 8), np.float16),
             labels=np.zeros(3, np.uint8), iteration=np.arange(3))
    res = iosg("train-classifiers", "--data", str(run), "--out", str(tmp_path / "out"))
    refused(res, str(part), "features must be float (N, 5)", "move this part file out of the folder",
            "'iosg train-dqn --run RUN'")
    assert "CoordinatorRecorder" not in res.stderr and not (tmp_path / "out").exists()
    part.unlink()
    rec = CoordinatorRecorder(run)
    rec.add(np.zeros(5), np.zeros((8, 8)), 1, 4)
    other = CoordinatorRecorder(run)                        # a second writer's part for the same iterations
    other.add(np.zeros(5), np.zeros((8, 8)), 0, 4)
    other.flush()
    with pytest.raises(IosgError) as info:
        rec.flush()
    assert f"rerun 'iosg train-dqn --run {run}'" in str(info.value) and "resume_iteration" not in str(info.value)
