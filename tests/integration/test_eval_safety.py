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
from iosg_cli.errors import IosgError
from iosg_cli.evaluation.report import write_report
from iosg_cli.evaluation.runner import EvalConfig, TrialResult, describe_anomalies, summarise
from iosg_cli.scene.shipped import shipped_root
from iosg_cli.env import Anomaly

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


def test_scene_arguments_name_each_scene_once_and_are_validated(tmp_path):
    from iosg_cli.commands.eval import expand_scenes
    from iosg_cli.scene.shipped import shipped_scene_files

    scene = tmp_path / "s.yaml"
    scene.write_text(SCENE.read_text())
    assert expand_scenes([str(scene), str(tmp_path), str(tmp_path / "*.yaml")]) == [scene]
    assert expand_scenes(["coordination-04", str(SCENE)]) == [SCENE]
    assert expand_scenes([]) == shipped_scene_files() and len(shipped_scene_files()) >= 16
    (tmp_path / "empty").mkdir()
    with pytest.raises(IosgError, match="no scene"):
        expand_scenes([str(tmp_path / "empty")])
    (tmp_path / "bad.yaml").write_text("objects: 3\n")
    with pytest.raises(IosgError) as info:
        expand_scenes([str(tmp_path)])
    assert "bad.yaml" in str(info.value)


def test_the_model_is_an_input_and_is_fetched_only_after_the_output_checks(tmp_path):
    """--similarity-model's files may not be --out; a zoo model that would need a download is not fetched (here it would
    fail offline) before --out and --record are checked."""
    from iosg_cli.models.tsn import TSN, save_tsn

    model = save_tsn(TSN(width=8), tmp_path / "model")
    before = (model / "config.json").read_bytes()
    res = iosg("eval", str(SCENE), "--policy", "random", "--trials", "1", "--similarity-model", str(model),
               "--out", str(model / "config.json"))
    assert res.returncode == 2 and "would replace the input" in res.stderr and "Traceback" not in res.stderr
    assert (model / "config.json").read_bytes() == before and "overall" not in res.stdout
    registry = tmp_path / "registry.yaml"
    registry.write_text("models:\n  - name: far-away\n    kind: tsn\n    description: only on the hub\n"
                        "    files:\n" + "".join(f"      - {{path: {f}, sha256: {'a' * 64}}}\n"
                                                for f in ("config.json", "model.safetensors")) +
                        "    hub: {repo_id: nobody/far-away}\n    license: MIT\n    command: none\n")
    env = {**os.environ, "IOSG_ZOO_REGISTRY": str(registry), "HF_HUB_OFFLINE": "1",
           "HF_HUB_CACHE": str(tmp_path / "cache")}
    for option, value in (("--out", "/proc/x.json"), ("--record", str(registry))):
        args = ["eval", str(SCENE), "--policy", "random", "--trials", "1", "--similarity-model", "zoo:far-away",
                "--out", str(tmp_path / "r.json"), option, value]
        res = subprocess.run([sys.executable, "-m", "iosg_cli", *args], capture_output=True, text=True, env=env)
        assert res.returncode == 2 and option in res.stderr and "HF_HUB_OFFLINE" not in res.stderr, res.stderr
    res = subprocess.run([sys.executable, "-m", "iosg_cli", "eval", str(SCENE), "--policy", "random", "--trials",
                          "1", "--similarity-model", "zoo:far-away", "--out", str(tmp_path / "r.json")],
                         capture_output=True, text=True, env=env)
    assert res.returncode == 2 and "HF_HUB_OFFLINE" in res.stderr              # the fetch comes next
    assert not (tmp_path / "r.json").exists()


def test_the_tsn_backend_without_a_model_protects_the_shipped_default():
    from iosg_cli.evaluation.inputs import similarity_model_inputs
    from iosg_cli.zoo.resolve import resolve_model

    shipped = resolve_model("zoo:tsn-default")
    for similarity in ("tsn", "iosg:tsn"):
        assert {shipped, shipped / "config.json", shipped / "model.safetensors"} <= set(
            similarity_model_inputs(similarity, None))
    assert similarity_model_inputs("color-hist", None) == [] and similarity_model_inputs(None, None) == []


def _saved_file(message: str) -> Path:
    saved = re.search(r"saved to (\S+iosg-results-\S+\.json)", message)
    assert saved, message
    return Path(saved.group(1))


def test_a_failed_write_keeps_the_results_in_a_new_file(tmp_path):
    """The report's folder cannot be created (its parent became a file after the checks): the write fails
    with a clear error and the whole report is saved to a named new file instead."""
    blocker = tmp_path / "sub"
    blocker.write_text("not a folder")
    report = summarise([_trial(0, True), _trial(1, False)], EvalConfig(trials=2))
    with pytest.raises(IosgError) as info:
        write_report(report, blocker / "r.json")
    assert "could not write" in info.value.message and info.value.source == "--out" and info.value.fix
    kept = _saved_file(info.value.message)
    try:
        assert json.loads(kept.read_text()) == json.loads(json.dumps(report))
    finally:
        kept.unlink()
    assert blocker.read_text() == "not a folder" and list(tmp_path.iterdir()) == [blocker]


def test_a_report_that_is_not_json_is_kept_and_nothing_half_written(tmp_path):
    """A value JSON cannot express: no traceback, nothing at --out, every other value saved."""
    report = summarise([_trial(0, True), _trial(1, False)], EvalConfig(trials=2))
    report["odd"] = {"value": object()}
    out = tmp_path / "r.json"
    with pytest.raises(IosgError) as info:
        write_report(report, out)
    assert "could not be turned into JSON" in info.value.message and "nothing was written" in info.value.message
    kept = _saved_file(info.value.message)
    try:
        saved = json.loads(kept.read_text())
    finally:
        kept.unlink()
    assert saved["odd"]["value"].startswith("<object: ") and saved["overall"] == report["overall"]
    assert len(saved["trial_results"]) == 2
    assert list(tmp_path.iterdir()) == []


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


@pytest.mark.skipif(not list(Path("/proc/self/task").glob("*/children")),
                    reason="needs /proc/PID/task/TID/children to find child processes")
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
            assert "interrupted" in stderr and "no report was written" in stderr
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
    assert reason == "invalid scene: exploded (b): speed 4.1 m/s, z = 0.8 m"    # only what invalidates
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
