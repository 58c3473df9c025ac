"""iosg train-dqn end to end: stages, run folders, exact resume after a kill, one writer per run folder, config
errors and damaged checkpoints."""

import os
import shutil
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from support.runs import held_lock, last_checkpoint, last_weights as weights, log_rows as rows, tree  # noqa: E402

TINY = """\
similarity: oracle
segmenter: oracle
episode_motions: 3
checkpoint_every: 4
replay_capacity: 40
batch_size: 2
target_sync: 5
stored_future: true
dqn: {width: 4, num_rotations: 8, rotate_stride: 4}
coordinator: {min_samples: 2, batch_size: 4, update_every: 2, steps_per_update: 1}
stages:
  - {name: s1, kind: greedy, iterations: 5, scene: stage1-3-obstacles, epsilon_start: 0.5, epsilon_end: 0.3,
     updates: 2}
  - {name: s2, kind: grasp-only, iterations: 3, scene: stage1-3-obstacles, train_coordinator: true}
  - {name: s3, kind: coordinator, iterations: 3, scene: stage1-3-obstacles, train_coordinator: true}
"""


def iosg(*args, **kw):
    return subprocess.run([sys.executable, "-m", "iosg_cli", *args], capture_output=True, text=True, **kw)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    folder = tmp_path_factory.mktemp("tiny")
    (folder / "tiny.yaml").write_text(TINY)
    run = folder / "straight"
    res = iosg("train-dqn", "--run", str(run), "--config", str(folder / "tiny.yaml"), "--seed", "3")
    assert res.returncode == 0, res.stderr
    return folder, run


def test_a_run_goes_through_the_stages_and_writes_its_folder(tiny):
    _, run = tiny
    log = rows(run)
    assert [r["stage"] for r in log][0] == "s1" and log[-1]["stage"] == "s3"
    assert int(log[-1]["iteration"]) >= 11
    assert {r["primitive"] for r in log if r["stage"] == "s2"} == {"grasp"}     # stage 2 grasps only
    last = run / "checkpoints" / (run / "checkpoints" / "last").read_text().strip()
    for name in ("dqn/config.json", "dqn/model.safetensors", "coordinator/config.json",
                 "gti-coordinator/model.safetensors", "replay.npz", "optimizer.safetensors", "trainer_state.json"):
        assert (last / name).is_file(), name
    assert (run / "curves.png").stat().st_size > 1000 and list((run / "coordinator").glob("part-*.npz"))
    replay = np.load(last / "replay.npz")
    future, done = replay["field.future"], replay["field.done"]      # stored_future: values kept per transition
    assert len(future) == len(done) > 0 and np.isfinite(future).all()
    assert (future[done] == 0).all() and (future[~done] != 0).all()
    from iosg_cli.policy.coordinator import load_bundle

    dqn, coord = load_bundle(run)
    assert dqn.config.num_rotations == 8 and coord.config.variant == "iosg"


def test_a_killed_run_resumes_to_exactly_the_uninterrupted_result(tiny):
    folder, straight = tiny
    run = folder / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "iosg_cli", "train-dqn", "--run", str(run), "--config",
                             str(folder / "tiny.yaml"), "--seed", "3"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 300
    try:
        while time.monotonic() < deadline and proc.poll() is None and '"pid"' not in _lock_text(run):
            time.sleep(0.05)
        second = iosg("train-dqn", "--run", str(run))                 # a second writer, while the first trains
        assert second.returncode == 2 and f"pid {proc.pid} on {socket.gethostname()}" in second.stderr, second.stderr
        assert "iosg train-dqn --run" in second.stderr and "Traceback" not in second.stderr
        while time.monotonic() < deadline and proc.poll() is None:     # kill after the first checkpoint, mid-run
            pointer = run / "checkpoints" / "last"
            if pointer.is_file() and int(pointer.read_text()) >= 4 and len(rows(run)) > int(pointer.read_text()):
                break
            time.sleep(0.05)
        assert proc.poll() is None, "the run ended before it could be killed"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    finally:
        if proc.poll() is None:
            proc.kill()
    from iosg_cli.run_lock import read_holder

    assert read_holder(run)["pid"] == proc.pid          # the killed run's details stay; its OS lock went with it
    res = iosg("train-dqn", "--run", str(run))
    assert res.returncode == 0, res.stderr
    assert rows(run) == rows(straight)                  # nothing of the refused second writer mixed in
    a, b = weights(run), weights(straight)
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


def _lock_text(run):
    try:
        return (run / "iosg.lock").read_text()
    except OSError:
        return ""


def test_a_second_writer_is_refused_naming_the_holder_and_a_killed_holder_blocks_nothing(tmp_path, tiny):
    _, straight = tiny
    run = tmp_path / "run"
    shutil.copytree(straight, run)
    with held_lock(run) as holder:
        before = tree(run)
        res = iosg("train-dqn", "--run", str(run))
        assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
        assert f"another process is writing in this folder: pid {holder.pid} on {socket.gethostname()}" in res.stderr
        assert "running: python -c" in res.stderr and "give another --run folder" in res.stderr
        assert tree(run) == before                        # log.csv, checkpoints and the holder's details untouched
        os.kill(holder.pid, signal.SIGKILL)
        holder.wait()
    res = iosg("train-dqn", "--run", str(run))           # the OS let the killed holder's lock go
    assert res.returncode == 0, res.stderr
    assert rows(run) == rows(straight)


DAMAGES = {"garbage": lambda p: p.write_text("garbage{"), "truncate": lambda p: p.write_bytes(p.read_bytes()[:200]),
           "remove": lambda p: p.unlink(), "no iteration": lambda p: p.write_text(
               p.read_text().replace('"iteration"', '"iterations"', 1))}


@pytest.mark.parametrize("name, damage, problem", [
    ("trainer_state.json", "garbage", "not valid JSON"),
    ("trainer_state.json", "no iteration", "incomplete: it lacks 'iteration'"),
    ("optimizer.safetensors", "truncate", "truncated or corrupt"),
    ("target_dqn.safetensors", "remove", "missing"),
    ("optimizer_iosg.safetensors", "truncate", "truncated or corrupt"),
    ("optimizer_gti.json", "garbage", "not valid JSON"),
])
def test_a_damaged_checkpoint_file_is_refused_naming_it_and_the_fix(tmp_path, tiny, name, damage, problem):
    _, straight = tiny
    run = tmp_path / "run"
    shutil.copytree(straight, run)
    last = last_checkpoint(run)
    earlier = sorted(p.name for p in last.parent.iterdir() if p.name.isdigit())[-2]
    DAMAGES[damage](last / name)
    before = tree(run)
    res = iosg("train-dqn", "--run", str(run))
    assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
    assert f"{last / name}: the checkpoint file is {problem}" in res.stderr, res.stderr
    assert f"resume from the earlier checkpoint {earlier} (write {earlier} into" in res.stderr
    assert tree(run) == before


def test_the_fix_for_a_damaged_checkpoint_resumes_from_the_earlier_one_exactly(tmp_path, tiny):
    _, straight = tiny
    run = tmp_path / "run"
    shutil.copytree(straight, run)
    last = last_checkpoint(run)
    (last / "trainer_state.json").write_text("garbage{")
    earlier = sorted(p.name for p in last.parent.iterdir() if p.name.isdigit())[-2]
    (last.parent / "last").write_text(earlier + "\n")          # what the refusal says to do
    res = iosg("train-dqn", "--run", str(run))
    assert res.returncode == 0, res.stderr
    assert rows(run) == rows(straight)
    a, b = weights(run), weights(straight)
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


def test_bad_configs_and_foreign_folders_are_refused(tmp_path, tiny):
    folder, straight = tiny
    bad = tmp_path / "bad.yaml"
    bad.write_text(TINY.replace("kind: greedy", "kind: greedyy"))
    res = iosg("train-dqn", "--run", str(tmp_path / "r"), "--config", str(bad))
    assert res.returncode == 2 and "stages[0].kind" in res.stderr and "Traceback" not in res.stderr
    assert not (tmp_path / "r").exists()
    bad.write_text(TINY.replace("batch_size: 2", "batchsize: 2"))
    res = iosg("train-dqn", "--run", str(tmp_path / "r"), "--config", str(bad))
    assert res.returncode == 2 and "batchsize" in res.stderr
    for broken, field in ((TINY.replace("width: 4", "widht: 4"), "dqn.widht"),
                          (TINY.replace("scene: stage1-3-obstacles, train", "scene: nowhere, train", 1), "stages[1].scene"),
                          (TINY.replace("similarity: oracle", "similarity: oracel"), "similarity"),
                          (TINY.replace("min_samples: 2", "min_samples: 1"), "coordinator.min_samples")):
        bad.write_text(broken)
        res = iosg("train-dqn", "--run", str(tmp_path / "r"), "--config", str(bad))
        assert res.returncode == 2 and field in res.stderr and "Traceback" not in res.stderr, res.stderr
        assert not (tmp_path / "r").exists()
    res = iosg("train-dqn", "--run", str(tmp_path / "r"), "--similarity", "nosuch")
    assert res.returncode == 2 and "nosuch" in res.stderr and not (tmp_path / "r").exists()
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep me")
    res = iosg("train-dqn", "--run", str(foreign), "--config", str(folder / "tiny.yaml"))
    assert res.returncode == 2 and "not made by" in res.stderr
    assert sorted(p.name for p in foreign.iterdir()) == ["notes.txt"]
    res = iosg("train-dqn", "--run", str(straight), "--config", str(folder / "tiny.yaml"), "--seed", "4")
    assert res.returncode == 2 and "--seed 3" in res.stderr


def test_warm_start_from_the_oracle_comes_first_and_is_recorded(tmp_path):
    (tmp_path / "tiny.yaml").write_text(TINY.replace("iterations: 5,", "iterations: 2,").replace(
        "iterations: 3, scene: stage1-3-obstacles, train_coordinator: true}\n  - {name: s3",
        "iterations: 2, scene: stage1-3-obstacles, train_coordinator: true}\n  - {name: s3"))
    run = tmp_path / "warm"
    # 8 oracle motions with checkpoint_every 4 and episodes of at most 3 motions: a checkpoint falls inside the
    # oracle stage, and the oracle's tries after it are recorded under the iteration they belong to
    res = iosg("train-dqn", "--run", str(run), "--config", str(tmp_path / "tiny.yaml"), "--warm-start", "oracle",
               "--warm-start-iterations", "8")
    assert res.returncode == 0, res.stderr
    log = rows(run)
    assert log[0]["stage"] == "warm-start-oracle" and {r["stage"] for r in log} >= {"warm-start-oracle", "s1"}
    assert sum(r["stage"] == "warm-start-oracle" for r in log) >= 8     # a stage ends at an episode end
    import json

    recorded = json.loads((run / "iosg-run.json").read_text())["config"]["stages"]
    assert recorded[0]["kind"] == "oracle" and recorded[0]["iterations"] == 8
    # DQfD: each oracle motion is a demonstration; the grasps it simulated before acting are labelled tries
    # (their target is their reward), kept apart from the replay's transitions; DAgger: later stages try the
    # oracle's candidates on the learner's states
    from iosg_cli.train.labels import SOURCE_CODES, LabelStore
    from iosg_cli.train.replay import PrioritizedReplay

    last = run / "checkpoints" / (run / "checkpoints" / "last").read_text().strip()
    store = LabelStore.load(last / "labels.npz")
    oracle_motions = sum(r["stage"] == "warm-start-oracle" for r in log)
    assert store.counts()["demos"] == oracle_motions
    sources = store._source[:store.items_added]
    assert (sources == SOURCE_CODES["oracle"]).sum() >= 1 and recorded[1]["oracle_tries"] > 0
    assert len(PrioritizedReplay.load(last / "replay.npz")) <= len(log)      # executed motions only
    assert all(np.isfinite(float(r["margin_loss"])) for r in log if r["stage"] == "warm-start-oracle")
    res = iosg("train-dqn", "--run", str(tmp_path / "x"), "--warm-start", "teacher")
    assert res.returncode == 2 and "--warm-start" in res.stderr


def test_a_compact_copy_leaves_the_buffers_out_and_resumes_to_the_end(tiny, tmp_path):
    folder, _ = tiny
    run = tmp_path / "cut"
    res = iosg("train-dqn", "--run", str(run), "--config", str(folder / "tiny.yaml"), "--seed", "3", "--iterations", "4")
    assert res.returncode == 0, res.stderr
    small = tmp_path / "small"
    res = iosg("train-dqn", "--run", str(run), "--compact", str(small))
    assert res.returncode == 0, res.stderr
    ckpt = small / "checkpoints" / (small / "checkpoints" / "last").read_text().strip()
    assert (ckpt / "compact.json").is_file() and (ckpt / "dqn" / "model.safetensors").is_file()
    assert not (ckpt / "replay.npz").exists() and not (ckpt / "labels.npz").exists()
    assert list((small / "coordinator").glob("part-*.npz")) or not list((run / "coordinator").glob("part-*.npz"))
    before = len(rows(small))
    res = iosg("train-dqn", "--run", str(small))
    assert res.returncode == 0, res.stderr
    log = rows(small)
    assert len(log) > before and log[-1]["stage"] == "s3"
    assert [int(r["iteration"]) for r in log] == list(range(1, len(log) + 1))
    res = iosg("train-dqn", "--run", str(run), "--compact", str(small))        # never into a folder in use
    assert res.returncode == 2 and "not empty" in res.stderr


def test_scanned_states_are_labelled_tries_over_the_target_and_their_loss_is_logged(tmp_path):
    (tmp_path / "tiny.yaml").write_text(TINY.replace(
        "dqn: {width: 4", "labels: {scan_fraction: 1.0, scan_stride_px: 6, scan_rotations: 1, scan_batch: 1}\n"
        "dqn: {width: 4").replace("iterations: 5,", "iterations: 3,").replace(
        "{name: s3, kind: coordinator, iterations: 3,", "{name: s3, kind: coordinator, iterations: 3, scan: false,"))
    run = tmp_path / "scan"
    res = iosg("train-dqn", "--run", str(run), "--config", str(tmp_path / "tiny.yaml"), "--seed", "1")
    assert res.returncode == 0, res.stderr
    from iosg_cli.train.labels import SOURCE_CODES, LabelStore

    store = LabelStore.load(last_checkpoint(run) / "labels.npz")
    counts = store.counts()
    assert counts["scanned_states"] >= 2 and counts["scan_tries"] >= 10
    scans = store._source[:store.items_added] == SOURCE_CODES["scan"]
    assert set(store._action[:store.items_added][scans, 0]) == {1}                    # grasps only
    assert (store._action[:store.items_added][scans, 1] < 4).all()                  # r in [0, K/2)
    # a failed scanned grasp on the target is worth 0.5, one that held it 1.0 (no future value)
    assert set(np.round(store._reward[:store.items_added][scans], 3)) <= {0.0, 0.5, 1.0}
    log = rows(run)
    assert any(np.isfinite(float(r["scan_loss"])) for r in log)
    # s1 scans every state where the target shows (scan_fraction 1); s3 has scan: false, so at most the
    # 7 planned tries (3 best, 2 on the target, 1 on another object, 1 push)
    assert max(int(r["tries"]) for r in log if r["stage"] == "s1") > 7
    assert max(int(r["tries"]) for r in log if r["stage"] == "s3") <= 7
