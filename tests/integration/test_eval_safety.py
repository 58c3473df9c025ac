"""iosg eval never loses or replaces files and never leaves workers behind (real subprocess runs)."""

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rich.console import Console

from iosg_cli.commands.eval import invalid_lines, results_table
from iosg_cli.evaluation.runner import EvalConfig, TrialResult, describe_anomalies, summarise
from iosg_cli.scene.shipped import shipped_root
from iosg_cli.sim.env import Anomaly

SCENE = shipped_root() / "coordination" / "coordination-04.yaml"


def iosg(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "iosg_cli", *args], capture_output=True, text=True, cwd=cwd)


def test_out_equal_to_the_input_is_refused(tmp_path):
    scene = tmp_path / "s.yaml"
    scene.write_text(SCENE.read_text())
    before = scene.read_bytes()
    for out in (scene, tmp_path):               # the input itself, and the folder that holds it
        res = iosg("eval", str(scene), "--policy", "random", "--trials", "1", "--out", str(out))
        assert res.returncode == 2, res.stderr
        assert "--out" in res.stderr and "would replace the input" in res.stderr and "fix:" in res.stderr
        assert "Traceback" not in res.stderr and "overall" not in res.stdout
    assert scene.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.yaml"]


@pytest.mark.parametrize("option, value", [("--out", "/proc/x.json"), ("--record", "/proc/rec"), ("--record", "FILE")])
def test_unwritable_outputs_are_refused_before_the_first_trial(tmp_path, option, value):
    if value == "FILE":
        value = str(tmp_path / "already-a-file")
        Path(value).write_text("keep me")
    args = ["eval", str(SCENE), "--policy", "random", "--trials", "1", "--out", str(tmp_path / "r.json")]
    res = iosg(*args, option, value)
    assert res.returncode == 2, res.stdout + res.stderr
    assert option in res.stderr and "fix:" in res.stderr and "Traceback" not in res.stderr
    assert "overall" not in res.stdout                     # no trial was run
    assert not (tmp_path / "r.json").exists()
    if value.endswith("already-a-file"):
        assert Path(value).read_text() == "keep me"


def test_a_failed_write_prints_the_table_and_keeps_the_results(tmp_path):
    """The output folder becomes impossible to create while the trials run: the table still prints,
    the exit code is 2 and the results are saved to a named file instead."""
    out = tmp_path / "sub" / "r.json"
    record = tmp_path / "rec"
    proc = subprocess.Popen([sys.executable, "-m", "iosg_cli", "eval", str(SCENE), "--policy", "random",
                             "--trials", "1", "--max-motions", "2", "--out", str(out), "--record", str(record)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not list(record.rglob("step_00.png")):          # the output checks have passed
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.05)
    (tmp_path / "sub").write_text("not a folder")          # now the report cannot be written there
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 2, stderr
    assert "coordination-04" in stdout and "overall" in stdout
    assert "could not write" in stderr and "Traceback" not in stderr
    saved = re.search(r"saved to (\S+iosg-results-\S+\.json)", stderr.replace("\n", ""))
    assert saved, stderr
    kept = Path(saved.group(1))
    try:
        report = json.loads(kept.read_text())
        assert len(report["trial_results"]) == 1 and report["cases"][0]["scene"] == "coordination-04"
    finally:
        kept.unlink()
    assert (tmp_path / "sub").read_text() == "not a folder"


def _descendants(pid: int) -> set[int]:
    found, todo = set(), [pid]
    while todo:
        p = todo.pop()
        for children in Path(f"/proc/{p}/task").glob("*/children"):
            try:
                kids = {int(c) for c in children.read_text().split()}
            except OSError:
                continue
            todo.extend(kids - found)
            found |= kids
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state not in ("Z", "X")


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_text(errors="replace")
    except OSError:
        return ""


def _ignores_sigint(pid: int) -> bool:
    try:
        text = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    mask = int(re.search(r"SigIgn:\s*([0-9a-f]+)", text).group(1), 16)
    return bool(mask & (1 << (signal.SIGINT - 1)))


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs /proc to find child processes")
@pytest.mark.parametrize("signum, to_group, code", [(signal.SIGTERM, False, 143), (signal.SIGINT, True, 130),
                                                    (signal.SIGKILL, False, -9)])
def test_a_signal_stops_the_workers_and_writes_nothing(tmp_path, signum, to_group, code):
    """SIGTERM to the parent (kill PID), SIGINT to the whole group (Ctrl-C) or SIGKILL to the parent
    (workers notice they are orphans): no worker survives."""
    run = tmp_path / "run"
    run.mkdir()
    out = run / "r.json"
    log = (tmp_path / "stdout.txt").open("w"), (tmp_path / "stderr.txt").open("w")   # files: workers may hold them
    proc = subprocess.Popen([sys.executable, "-m", "iosg_cli", "eval", "coordination", "--policy", "random",
                             "--trials", "5", "--workers", "2", "--out", str(out)],
                            stdout=log[0], stderr=log[1], start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    children: set[int] = set()
    try:
        deadline = time.monotonic() + 60
        while len({c for c in children if "spawn_main" in _cmdline(c)}) < 2:   # both workers started
            assert proc.poll() is None and time.monotonic() < deadline, "the run ended before its workers started"
            children = _descendants(proc.pid)
            time.sleep(0.1)
        workers = {c for c in children if "spawn_main" in _cmdline(c)}
        settled = time.monotonic() + 15                     # and set up (not still importing)
        while not all(_ignores_sigint(w) for w in workers) and time.monotonic() < settled:
            time.sleep(0.1)
        time.sleep(0.5)                                     # a trial is under way
        children = _descendants(proc.pid)
        if to_group:
            os.killpg(proc.pid, signum)
        else:
            os.kill(proc.pid, signum)
        proc.wait(timeout=20)
        deadline = time.monotonic() + 5
        while any(_alive(c) for c in children) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not [c for c in children if _alive(c)], "worker processes outlived their parent"
        stderr = (tmp_path / "stderr.txt").read_text()
        assert proc.returncode == code, stderr
        assert "Traceback" not in stderr
        if signum != signal.SIGKILL:
            assert "interrupted" in stderr and "no results were written" in stderr
        assert list(run.iterdir()) == []                     # no --out, no temporary file
    finally:                                                # a failing run leaves nothing behind either
        for pid in [*(c for c in children if _alive(c)), proc.pid]:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        proc.wait()
        for handle in log:
            handle.close()


def _trial(trial: int, success: bool, valid: bool = True, reason: str = "target grasped", tries=None):
    return TrialResult("packed", "packed.yaml", "coordination", trial, 0, success, 1 if valid else 0, valid, reason,
                       1, 5, 0.1, steps=[{}] if valid else [], lookahead_tries=tries)


def test_invalid_trials_are_counted_and_explained_per_case():
    reason = "invalid scene: " + describe_anomalies([Anomaly("left_workspace", "a", "at x = 0.9"),
                                                     Anomaly("exploded", "b", "speed 4.1 m/s, z = 0.8 m")])
    assert reason == "invalid scene: exploded b (speed 4.1 m/s, z = 0.8 m)"    # only what invalidates
    results = [_trial(0, True, tries=6), _trial(1, False, False, reason), _trial(2, False, False, reason),
               _trial(3, False, tries=2)]
    report = summarise(results, EvalConfig(trials=4))
    case = report["cases"][0]
    assert case["invalid_trials"] == 2 and case["valid_trials"] == 2 and case["success_rate"] == 0.5
    assert case["invalid"] == [{"trial": 1, "reason": reason}, {"trial": 2, "reason": reason}]
    assert case["lookahead_tries_per_decision"] == 4.0 and report["overall"]["lookahead_tries_per_decision"] == 4.0
    lines = invalid_lines(report)
    assert len(lines) == 1
    console = Console(record=True, width=200)
    console.print(results_table(report))
    for line in lines:
        console.print(line)
    text = console.export_text()
    assert "packed: 2 of 4 trials invalid" in text and "trials 1, 2: " + reason in text
    assert "sim tries / decision" in text and "4.00" in text
