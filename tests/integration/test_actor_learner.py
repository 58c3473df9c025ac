"""train-dqn --actors N: actors collect, the learner trains; same result on local processes and Ray; exact resume."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from iosg_cli.train.actor_learner import actor_exponent

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from support.runs import held_lock, last_checkpoint as last, log_rows as rows, same_weights, tree  # noqa: E402

SMALL = """\
similarity: oracle
segmenter: oracle
episode_motions: 3
checkpoint_every: 3
replay_capacity: 40
batch_size: 2
target_sync: 4
stored_future: true
dqn: {width: 4, num_rotations: 8, rotate_stride: 4}
coordinator: {min_samples: 2, batch_size: 4, update_every: 2, steps_per_update: 1}
stages:
  - {name: s1, kind: greedy, iterations: 4, scene: stage1-3-obstacles, epsilon_start: 0.5, epsilon_end: 0.3}
  - {name: s3, kind: coordinator, iterations: 4, scene: stage1-3-obstacles, train_coordinator: true}
"""


def iosg(*args, **kw):
    return subprocess.run([sys.executable, "-m", "iosg_cli", *args], capture_output=True, text=True, **kw)


@pytest.fixture(scope="module")
def straight(tmp_path_factory):
    folder = tmp_path_factory.mktemp("actors")
    (folder / "small.yaml").write_text(SMALL)
    run = folder / "straight"
    res = iosg("train-dqn", "--run", str(run), "--config", str(folder / "small.yaml"), "--seed", "3", "--actors", "2")
    assert res.returncode == 0, res.stderr
    return folder, run


def test_actors_feed_the_learner_through_every_stage(straight):
    _, run = straight
    log = rows(run)
    assert log[0]["stage"] == "s1" and log[-1]["stage"] == "s3" and int(log[-1]["iteration"]) >= 8
    assert [int(r["iteration"]) for r in log] == list(range(1, len(log) + 1))
    assert {int(r["episode"]) for r in log} >= {0, 1}                 # both actors' episodes reached the learner
    losses = [float(r["loss"]) for r in log if r["loss"] not in ("", "nan")]
    assert losses and np.isfinite(losses).all()
    state = json.loads((last(run) / "trainer_state.json").read_text())
    assert state["actors"] == 2 and state["updates"] > 0
    replay = np.load(last(run) / "replay.npz")
    priorities = replay["priorities"]                                # actors' initial priorities: |y - Q|, not
    assert len(priorities) > 0 and np.isfinite(priorities).all()     # one shared maximum
    assert (priorities > 0).all() and len(np.unique(np.round(priorities, 6))) > 1
    summary = json.loads((run / "summary.json").read_text())
    assert summary["actors"] == 2 and summary["finished"]


def test_a_stopped_actor_run_resumes_to_exactly_the_uninterrupted_result(straight):
    folder, run = straight
    part = folder / "stopped"
    res = iosg("train-dqn", "--run", str(part), "--config", str(folder / "small.yaml"), "--seed", "3",
               "--actors", "2", "--iterations", "3")
    assert res.returncode == 0, res.stderr
    assert 3 <= int(rows(part)[-1]["iteration"]) < int(rows(run)[-1]["iteration"])
    res = iosg("train-dqn", "--run", str(part), "--actors", "2")
    assert res.returncode == 0, res.stderr
    assert rows(part) == rows(run) and same_weights(part, run)
    res = iosg("train-dqn", "--run", str(part), "--actors", "3")        # another actor count: not the same run
    assert res.returncode != 0 and "--actors 2" in res.stdout + res.stderr
    res = iosg("train-dqn", "--run", str(part))
    assert res.returncode != 0 and "--actors 2" in res.stdout + res.stderr


def test_ray_actors_give_the_local_result(straight):
    pytest.importorskip("ray")
    folder, run = straight
    on_ray = folder / "ray"
    res = iosg("train-dqn", "--run", str(on_ray), "--config", str(folder / "small.yaml"), "--seed", "3",
               "--actors", "2", "--backend", "ray")
    assert res.returncode == 0, res.stderr
    assert rows(on_ray) == rows(run) and same_weights(on_ray, run)


def test_backend_without_actors_is_refused(tmp_path):
    res = iosg("train-dqn", "--run", str(tmp_path / "r"), "--backend", "ray")
    assert res.returncode != 0 and "--actors N" in res.stdout + res.stderr
    assert not (tmp_path / "r").exists()


def test_an_actor_run_on_a_folder_another_process_writes_in_is_refused(tmp_path):
    (tmp_path / "small.yaml").write_text(SMALL)
    run = tmp_path / "run"
    with held_lock(run) as holder:
        before = tree(run)
        res = iosg("train-dqn", "--run", str(run), "--config", str(tmp_path / "small.yaml"), "--actors", "2")
        assert res.returncode == 2 and f"pid {holder.pid}" in res.stderr and "Traceback" not in res.stderr
        assert "give another --run folder" in res.stderr and tree(run) == before     # no run.json, no log


def test_actor_epsilons_spread_from_the_schedule_to_greedier():
    assert actor_exponent(0, 1, 7.0) == 1.0
    assert [actor_exponent(a, 3, 1.0) for a in range(3)] == [1.0, 1.5, 2.0]
    assert 0.4 ** actor_exponent(2, 3, 1.0) < 0.4 ** actor_exponent(0, 3, 1.0)


def _spawned_workers(pid: int) -> list[int]:
    """The multiprocessing worker processes under ``pid`` (from /proc)."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        if ppid == pid and "multiprocessing" in cmdline and "spawn_main" in cmdline:
            found.append(int(entry.name))
    return found


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="finds the actor processes through /proc")
def test_a_killed_actor_is_replaced_and_training_goes_on_to_the_same_result(straight):
    import os
    import signal
    import time

    folder, run = straight
    killed = folder / "killed-actor"
    proc = subprocess.Popen([sys.executable, "-m", "iosg_cli", "train-dqn", "--run", str(killed), "--config",
                             str(folder / "small.yaml"), "--seed", "3", "--actors", "2"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline, victim = time.monotonic() + 240, None
        while time.monotonic() < deadline and proc.poll() is None and victim is None:
            log = killed / "log.csv"
            workers = _spawned_workers(proc.pid)
            if log.is_file() and len(rows(killed)) >= 1 and workers:     # mid-run: after the first round
                victim = workers[0]
                os.kill(victim, signal.SIGKILL)
            time.sleep(0.05)
        assert victim is not None, "the run ended before an actor could be killed"
        _, err = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert rows(killed) == rows(run) and same_weights(killed, run)
