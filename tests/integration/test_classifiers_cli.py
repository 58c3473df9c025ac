"""iosg train-classifiers and iosg eval-roc as users run them, on a run folder written by CoordinatorRecorder."""

import hashlib
import json
import shutil
import subprocess
import sys

import cv2
import numpy as np
import pytest

from iosg_cli.evaluation.roc import auc, roc_curve, youden_threshold
from iosg_cli.models.coordinator import load_coordinator
from iosg_cli.train.classifiers import score_samples
from iosg_cli.train.coordinator_data import CoordinatorRecorder, load_samples


def iosg(*args):
    return subprocess.run([sys.executable, "-m", "iosg_cli", *args], capture_output=True, text=True)


def digest(folder):
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """300 recorded grasps in three parts: success depends on q_g and on an object between the fingers."""
    folder = tmp_path_factory.mktemp("cls") / "run"
    rng = np.random.default_rng(0)
    rec = CoordinatorRecorder(folder)
    for it in range(300):
        y = int(rng.random() < 0.4)
        f = rng.normal(size=5)
        f[0] += 1.5 * y
        crop = rng.random((61, 61)) * 0.01
        off = 0 if y else int(rng.choice([-18, 18]))
        crop[25 + off:36 + off, 22:39] += 0.04 * (rng.random() < 0.8)
        rec.add(f, crop, y, it)
        if it % 100 == 99:
            rec.flush()
    return folder


def test_train_classifiers_then_eval_roc(run, tmp_path):
    before = digest(run)
    out = tmp_path / "out"
    res = iosg("train-classifiers", "--kind", "coordinator", "--data", str(run), "--out", str(out),
               "--min-grasps", "100", "--epochs", "5", "--batch-size", "32", "--seed", "1", "--threads", "1")
    assert res.returncode == 0, res.stderr
    assert "iosg" in res.stdout and "gti" in res.stdout and "val AUC" in res.stdout
    assert sorted(p.name for p in out.iterdir()) == ["coordinator", "gti-coordinator", "metrics.json", "roc-gti.png",
                                                     "roc-iosg.png", "validation-gti.npz", "validation-iosg.npz"]
    report = json.loads((out / "metrics.json").read_text())
    assert report["command"] == "train-classifiers" and report["grasps"] == 300
    for variant in ("iosg", "gti"):
        folder = {"iosg": "coordinator", "gti": "gti-coordinator"}[variant]
        config = json.loads((out / folder / "config.json").read_text())
        m = report["results"][variant]
        assert config["type"] == "iosg-coordinator" and config["variant"] == variant
        assert config["tau"] == m["tau"] and m["val_samples"] == 60 and m["train_samples"] == 240
        val = np.load(out / f"validation-{variant}.npz")       # the held-out scores give the reported numbers
        assert auc(*roc_curve(val["scores"], val["labels"])[:2]) == pytest.approx(m["val_auc"])
        assert youden_threshold(val["scores"], val["labels"])[0] == pytest.approx(m["tau"])
        assert cv2.imread(str(out / f"roc-{variant}.png")) is not None
    assert min(m["val_auc"] for m in report["results"].values()) > 0.7      # both learn from 240 grasps
    assert digest(run) == before                                   # the data folder is only read

    png, js = tmp_path / "roc.png", tmp_path / "roc.json"
    res = iosg("eval-roc", "--data", str(run), "--model", str(out / "coordinator"), "--out", str(png), "--json", str(js),
               "--min-grasps", "100")
    assert res.returncode == 0, res.stderr
    assert "AUC" in res.stdout and "tau (Youden)" in res.stdout
    summary = json.loads(js.read_text())
    samples = load_samples(run)
    scores = score_samples(load_coordinator(out / "coordinator"), samples)
    assert summary["grasps"] == 300 and summary["successes"] == int(samples["labels"].sum())
    assert summary["auc"] == pytest.approx(auc(*roc_curve(scores, samples["labels"])[:2]), abs=1e-6)
    assert summary["model_tau"] == pytest.approx(report["results"]["iosg"]["tau"])
    assert cv2.imread(str(png)).shape == (520, 1040, 3)

    res = iosg("eval-roc", "--scores", str(out / "validation-gti.npz"), "--out", str(png), "--min-grasps", "50")
    assert res.returncode == 0, res.stderr
    assert f"{report['results']['gti']['val_auc']:.3f}" in res.stdout

    res = iosg("train-classifiers", "--data", str(run), "--out", str(out), "--min-grasps", "100", "--epochs", "1")
    assert res.returncode == 2 and "exists and is not empty" in res.stderr and "--force" in res.stderr
    res = iosg("train-classifiers", "--data", str(run), "--out", str(out), "--min-grasps", "100", "--epochs", "1",
               "--force", "--threads", "1")
    assert res.returncode == 0, res.stderr                          # a previous output of this command is replaced
    assert json.loads((out / "metrics.json").read_text())["train_config"]["epochs"] == 1


def test_refusals_leave_nothing_behind(run, tmp_path):
    out = tmp_path / "out"
    res = iosg("train-classifiers", "--data", str(tmp_path / "nowhere"), "--out", str(out))
    assert res.returncode == 2 and "nowhere: the data folder does not exist" in res.stderr
    assert "Traceback" not in res.stderr and not out.exists()

    res = iosg("train-classifiers", "--data", str(run), "--out", str(out))       # 300 < the default 1000
    assert res.returncode == 2 and "300 recorded grasps" in res.stderr and "at least 1000" in res.stderr
    assert "--min-grasps" in res.stderr and not out.exists()

    broken = tmp_path / "broken"
    shutil.copytree(run, broken)
    part = broken / "coordinator" / "part-00000199.npz"
    part.write_bytes(part.read_bytes()[:5000])
    res = iosg("train-classifiers", "--data", str(broken), "--out", str(out), "--min-grasps", "100")
    assert res.returncode == 2 and str(part) in res.stderr and "truncated or corrupt" in res.stderr
    assert "fix:" in res.stderr and "Traceback" not in res.stderr and not out.exists()
    assert list(tmp_path.iterdir()) == [broken]                      # no temporary folder left either

    res = iosg("train-classifiers", "--data", str(run), "--out", str(run / "classifiers"), "--min-grasps", "100")
    assert res.returncode == 2 and "data folder" in res.stderr and not (run / "classifiers").exists()

    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep")
    res = iosg("train-classifiers", "--data", str(run), "--out", str(foreign), "--min-grasps", "100", "--force")
    assert res.returncode == 2 and "not a previous train-classifiers output" in res.stderr
    assert [p.name for p in foreign.iterdir()] == ["notes.txt"]

    png = tmp_path / "roc.png"
    for args, words in ((["--data", str(run), "--scores", str(run)], "exactly one of --data and --scores"),
                        (["--data", str(run)], "--data needs the coordinator"),
                        (["--scores", str(tmp_path / "none.npz")], "the scores file does not exist")):
        res = iosg("eval-roc", *args, "--out", str(png))
        assert res.returncode == 2 and words in res.stderr, res.stderr
    assert not png.exists()


def test_eval_roc_takes_bundles_train_dqn_runs_and_zoo_names(run, tmp_path):
    """--model as the help promises: a bundle's coordinator/ (or --variant gti's gti-coordinator/) is scored."""
    from iosg_cli.zoo.resolve import resolve_model

    bundle = resolve_model("zoo:coordination-default")
    dqn_run = tmp_path / "dqn-run"                       # a train-dqn run folder: checkpoints/<iteration>/ + last
    shutil.copytree(bundle, dqn_run / "checkpoints" / "00000005")
    (dqn_run / "checkpoints" / "last").write_text("00000005\n")
    samples = load_samples(run)
    png, js = tmp_path / "roc.png", tmp_path / "roc.json"
    for model, variant, part in (("zoo:coordination-default", [], "coordinator"), (str(dqn_run), [], "coordinator"),
                                 (str(dqn_run / "checkpoints" / "00000005"), ["--variant", "gti"], "gti-coordinator"),
                                 ("zoo:coordination-default", ["--variant", "gti"], "gti-coordinator")):
        res = iosg("eval-roc", "--data", str(run), "--model", model, *variant, "--out", str(png), "--json", str(js),
                   "--min-grasps", "100")
        assert res.returncode == 0, res.stderr
        summary, net = json.loads(js.read_text()), load_coordinator(bundle / part)
        assert summary["model"] == model and summary["variant"] == net.config.variant
        assert summary["model_tau"] == pytest.approx(net.config.tau)
        scores = score_samples(net, samples)
        assert summary["auc"] == pytest.approx(auc(*roc_curve(scores, samples["labels"])[:2]), abs=1e-6)


def test_eval_roc_refuses_a_missing_or_mismatched_variant(run, tmp_path):
    from iosg_cli.zoo.resolve import resolve_model

    bundle = resolve_model("zoo:coordination-default")
    only_fa = tmp_path / "only-fa"
    shutil.copytree(bundle / "coordinator", only_fa / "coordinator")
    png = tmp_path / "roc.png"
    for args, words in (
            (["--model", str(only_fa), "--variant", "gti"], [f"{only_fa}: no gti-coordinator/config.json in the "
                                                             "bundle", "OUT/gti-coordinator/", "'iosg'"]),
            (["--model", str(bundle / "coordinator"), "--variant", "gti"], ["'iosg' coordinator, expected 'gti'"]),
            (["--model", str(bundle), "--variant", "vpg"], ["--variant: unknown coordinator variant 'vpg'",
                                                            "iosg, gti"]),
            (["--model", str(tmp_path / "nowhere")], ["config.json not found"])):
        res = iosg("eval-roc", "--data", str(run), *args, "--out", str(png), "--min-grasps", "100")
        assert res.returncode == 2, res.stdout + res.stderr
        assert all(w in res.stderr for w in words) and "fix:" in res.stderr and "Traceback" not in res.stderr, \
            res.stderr
    res = iosg("eval-roc", "--scores", str(tmp_path / "s.npz"), "--variant", "gti", "--out", str(png))
    assert res.returncode == 2 and "--variant picks the coordinator of --model" in res.stderr
    assert not png.exists()


def test_eval_roc_refuses_scores_outside_zero_to_one(tmp_path):
    scores = tmp_path / "s.json"                     # scores of 1 to 2: the Youden tau would be above 1
    scores.write_text(json.dumps({"scores": [1.0, 1.2, 1.4, 1.6, 1.8, 2.0], "labels": [0, 0, 1, 0, 1, 1]}))
    png, out = tmp_path / "roc.png", tmp_path / "roc.json"
    res = iosg("eval-roc", "--scores", str(scores), "--out", str(png), "--json", str(out), "--min-grasps", "2")
    assert res.returncode == 2 and "Traceback" not in res.stderr, res.stdout + res.stderr
    assert f"{scores}: scores: entry 2 of 6 is 1.2, not a finite number in [0, 1]" in res.stderr
    assert "give grasp confidences p_c from 0 to 1" in res.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.json"]          # nothing written
