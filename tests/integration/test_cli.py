"""The iosg command as users run it (subprocesses of the installed entry point module)."""

import json
import os
import subprocess
import sys
import zipfile

import cv2
import pytest

from iosg_cli import __version__
from iosg_cli.scene.shipped import shipped_root


def iosg(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "iosg_cli", *args], capture_output=True, text=True, cwd=cwd)


def test_version_and_help():
    res = iosg("--version")
    assert res.returncode == 0 and res.stdout.strip() == f"iosg {__version__}"
    for cmd in (["--help"], ["eval", "--help"], ["scenes", "--help"], ["scenes", "validate", "--help"],
                ["scenes", "render", "--help"], ["scenes", "import-gti", "--help"], ["scenes", "list", "--help"],
                ["scenes", "generate", "--help"], ["scenes", "export-gti", "--help"]):
        res = iosg(*cmd)
        assert res.returncode == 0, cmd
        assert "Usage" in res.stdout


def test_eval_heuristic_on_a_shipped_scene_writes_json(tmp_path):
    out = tmp_path / "results.json"
    record = tmp_path / "rec"
    res = iosg("eval", str(shipped_root() / "coordination" / "coordination-02.yaml"), "--policy", "heuristic",
               "--trials", "3", "--seed", "3", "--out", str(out), "--record", str(record))
    assert res.returncode == 0, res.stderr
    report = json.loads(out.read_text())
    assert report["policy"] == "heuristic"
    case = report["cases"][0]
    assert case["scene"] == "coordination-02" and case["task"] == "coordination" and case["trials"] == 3
    trials = report["trial_results"]
    assert case["invalid_trials"] == 0 and case["invalid"] == []
    solved = [t for t in trials if t["success"]]
    assert len(solved) >= 2, [t["reason"] for t in trials]          # the oracle solves this scene
    for t in solved:                                                  # ... by grasping the target last
        assert t["reason"] == "target grasped" and t["steps"][-1]["grasped_target"]
        assert t["motions"] == len(t["steps"]) == t["grasps"] + t["pushes"]
    assert case["success_rate"] == len(solved) / 3
    assert case["mean_motions"] == pytest.approx(sum(t["motions"] for t in trials) / 3)
    for t in trials:                                                  # its simulated tries are on record
        assert t["lookahead_tries"] == sum(s["decision"]["lookahead_tries"] for s in t["steps"]) > 0
    assert report["overall"]["trials"] == 3 and report["overall"]["lookahead_tries_per_decision"] >= 1
    assert "coordination-02" in res.stdout and "overall" in res.stdout
    pngs = sorted(record.rglob("step_*.png"))
    assert pngs and cv2.imread(str(pngs[0])) is not None


def test_parallel_workers_give_the_serial_results(tmp_path):
    scene = str(shipped_root() / "coordination" / "coordination-04.yaml")
    runs = []
    for workers in (1, 2):
        out = tmp_path / f"w{workers}.json"
        assert iosg("eval", scene, "--policy", "random", "--trials", "2", "--seed", "5", "--workers", str(workers),
                    "--out", str(out)).returncode == 0
        trials = json.loads(out.read_text())["trial_results"]
        for t in trials:
            t.pop("seconds")
        runs.append(trials)
    assert runs[0] == runs[1]


@pytest.mark.parametrize("edit, expect", [
    (("color: violet", "color: not-a-colour"), "unknown colour"),
    (("shape: triangle", "shape: blob"), "unknown value 'blob'"),
    (("  target: true\n", "  target: true\n  mass_kg: 1\n"), "unknown field 'mass_kg'"),
    (("shape: triangle", "mesh: meshes/none.obj"), "mesh file not found"),
    (("position: [0.527, 0.0049, 0.021]", "position: [0.1, 0.0049, 0.021]"), "outside the workspace"),
    (("color: block\n", "color: block\n  target: true\n"), "marked as target"),
])
def test_malformed_scenes_fail_clearly_through_the_cli(tmp_path, edit, expect):
    text = (shipped_root() / "coordination" / "coordination-01.yaml").read_text()
    assert edit[0] in text
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace(edit[0], edit[1], 1))
    for args in (["scenes", "validate", str(bad)], ["eval", str(bad), "--trials", "1", "--out", str(tmp_path / "r.json")]):
        res = iosg(*args)
        assert res.returncode != 0
        assert expect in res.stderr and str(bad) in res.stderr and "fix:" in res.stderr
    assert not (tmp_path / "r.json").exists()


def test_unknown_policy_and_missing_scene(tmp_path):
    res = iosg("eval", "coordination", "--policy", "nope", "--out", str(tmp_path / "r.json"))
    assert res.returncode == 2 and "unknown policy 'nope'" in res.stderr and "heuristic" in res.stderr
    res = iosg("eval", str(tmp_path / "missing.yaml"))
    assert res.returncode == 2 and "no scene file matches" in res.stderr


def test_render_writes_a_picture(tmp_path):
    out = tmp_path / "scene.png"
    res = iosg("scenes", "render", "exploration-01", "--out", str(out))
    assert res.returncode == 0, res.stderr
    img = cv2.imread(str(out))
    assert img.shape[0] == 280 and img.shape[1] > 4 * 280


def test_validate_and_list_shipped():
    res = iosg("scenes", "validate", str(shipped_root()))
    assert res.returncode == 0 and res.stdout.count("ok") >= 20
    res = iosg("scenes", "list")
    assert res.returncode == 0 and "exploration-04" in res.stdout


def test_wheel_carries_the_scenes(tmp_path, root):
    res = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
                          "-w", str(tmp_path), str(root)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    wheel = next(tmp_path.glob("iosg-*.whl"))
    names = zipfile.ZipFile(wheel).namelist()
    assert sum(n.startswith("iosg_cli/shipped_scenes/coordination/") for n in names) == 8
    assert sum(n.startswith("iosg_cli/shipped_scenes/training/") for n in names) >= 3
    assert sum(n.startswith("iosg_cli/shipped_scenes/household/") for n in names) == 6
    assert "iosg_cli/shipped_scenes/objects/014_lemon/texture_map.jpg" in names      # household and confusing objects
    assert "iosg_cli/shipped_scenes/objects/README.md" in names
    assert "iosg_cli/app.py" in names
    assert "iosg_cli/shipped_zoo/tsn-default/model.safetensors" in names
    assert "iosg_cli/shipped_zoo/tsn-default/config.json" in names
    assert "iosg_cli/shipped_zoo/registry.yaml" in names
    # installed from the wheel (no checkout around it), the shipped scenes are found and run
    site = tmp_path / "site"
    assert subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(site),
                           str(wheel)], capture_output=True).returncode == 0
    env = {**os.environ, "PYTHONPATH": str(site)}
    res = subprocess.run([sys.executable, "-m", "iosg_cli", "scenes", "validate", "all"], capture_output=True,
                         text=True, cwd=tmp_path, env=env)
    assert res.returncode == 0, res.stderr
    assert res.stdout.count("ok  ") == 18     # the shipped test scenes, found without a checkout
    res = subprocess.run([sys.executable, "-c", "import iosg_cli.scene.shipped as s; "
                          "print(s.shipped_root()); print(len(s.shipped_scene_files()))"],
                         capture_output=True, text=True, cwd=tmp_path, env=env)
    root_line, count = res.stdout.split()
    assert root_line.startswith(str(site)) and int(count) == 18
    res = subprocess.run([sys.executable, "-c", "from iosg_cli.zoo.resolve import resolve_model; "
                          "print(resolve_model('zoo:tsn-default'))"], capture_output=True, text=True, cwd=tmp_path, env=env)
    assert res.stdout.strip().startswith(str(site)), res.stderr


@pytest.mark.parametrize("args, expected", [
    (["train-dqn-typo"], "No such command 'train-dqn-typo'"),
    (["scenes", "no-such-subcommand"], "No such command 'no-such-subcommand'"),
    (["eval", "--trials", "0"], "Invalid value for '--trials'"),
    (["eval", "--trials", "many"], "Invalid value for '--trials'"),
    (["eval", "--no-such-option"], "No such option: --no-such-option"),
    (["scenes", "render"], "Missing argument"),
    (["scenes", "import-gti", "case.txt"], "Missing option '--mesh-dir'"),
    (["zoo", "export", "run"], "Missing option"),
])
def test_usage_errors_print_one_message_and_exit_2(args, expected):
    res = iosg(*args)
    output = res.stdout + res.stderr
    assert res.returncode == 2, output
    assert expected in output, output
    assert "Traceback" not in output and "typer._click" not in output, output
    assert "Try 'iosg" in output             # points at the help


def test_the_installed_console_script_reports_usage_errors_too():
    script = os.path.join(os.path.dirname(sys.executable), "iosg")
    if not os.path.exists(script):
        pytest.skip("the console script is installed beside the interpreter only in a virtual environment")
    res = subprocess.run([script, "eval", "--trials", "0"], capture_output=True, text=True)
    assert res.returncode == 2 and "Traceback" not in res.stderr and "--trials" in res.stderr


def test_ci_runs_the_readme_test_command_in_a_fresh_venv(root):
    readme = (root / "README.md").read_text()
    ci = (root / ".ci" / "run").read_text()
    command = 'pip install torch==2.13.0 -e ".[test]" && python -m pytest -n 2'
    assert command in readme
    lines = [line.strip() for line in ci.splitlines() if line.strip() and not line.lstrip().startswith("#")]
    assert lines[-1] == command
    assert any("-m venv" in line for line in lines) and any("bin/activate" in line for line in lines)
    venv_line = next(i for i, line in enumerate(lines) if "-m venv" in line)
    assert venv_line < len(lines) - 1       # the venv is made before the test command runs
