"""Training-curve pictures (matplotlib, Agg canvas, no pyplot): written atomically, sized, not blank; empty input
still gives a picture."""

import subprocess
import sys
import threading

import cv2
import numpy as np
import pytest

from iosg_cli.train.plots import dqn_curves, training_curve

RED = (40, 39, 214)            # tab:red in BGR: the target-grasp success curve


def _picture(path, shape=None):
    assert path.is_file() and 5_000 < path.stat().st_size < 2_000_000
    assert not list(path.parent.glob(".*.tmp"))                     # written atomically: no temporary left
    img = cv2.imread(str(path))
    assert img is not None
    if shape is not None:
        assert img.shape[:2] == shape
    assert (img < 250).any(axis=2).mean() > 0.01                   # axes, ticks, text: not blank
    return img


def _near(img, bgr, tol=30):
    return (np.abs(img.astype(int) - np.array(bgr)).max(axis=2) < tol).sum()


def _log(n=600, seed=0, extra=True):
    rng = np.random.default_rng(seed)
    rows = []
    for it in range(1, n + 1):
        stage = "s1" if it <= n // 3 else ("s2" if it <= 2 * n // 3 else "s3")
        grasp = stage == "s2" or rng.random() < 0.6
        row = {"iteration": str(it), "stage": stage, "episode": str(it // 8), "primitive": "grasp" if grasp else "push",
               "reward": "0.5", "grasp_target": str(int(rng.random() < it / n)) if grasp else "-1",
               "loss": "" if it < 5 else str(abs(rng.normal(1.0 / (1 + it / 100), 0.05))),
               "epsilon": str(max(0.1, 0.5 - it / n)), "p_c": str(rng.random()) if stage == "s3" else "nan",
               "coordinator_loss": "0.6" if stage == "s3" else "nan", "seconds": "0.1"}
        if extra:
            row.update({"label_loss": str(0.2 / (1 + it / 50)) if it > 10 else "nan",
                        "margin_loss": "0.05" if it % 3 == 0 else "", "labels": "4"})
        rows.append(row)
    return rows


def test_dqn_curves_draw_every_panel(tmp_path):
    rows = _log()
    plain = _picture(dqn_curves(rows, tmp_path / "plain.png", 100))
    validation = [{"iteration": it, "grasp_auc": 0.5 + it / 2000, "top1_success": it / 1000,
                   "top1_success_graspable": "nan", "top1_on_target": None} for it in range(100, 601, 100)]
    path = dqn_curves(rows, tmp_path / "curves.png", 100, validation=validation)
    assert path == tmp_path / "curves.png"
    full = _picture(path)
    assert full.shape[0] > plain.shape[0] and full.shape[1] == plain.shape[1] == 1000   # the validation panel
    assert _near(full, RED) > 200                                  # the target-grasp success curve


def test_dqn_curves_size_and_old_logs(tmp_path):
    img = _picture(dqn_curves(_log(extra=False), tmp_path / "c.png", 200, size=(720, 400)), shape=(400, 720))
    assert _near(img, RED) > 50


@pytest.mark.parametrize("rows", [[], [{"iteration": "", "stage": "s1"}],
                                  [{"iteration": "1", "stage": "s1", "primitive": "push", "grasp_target": "-1",
                                    "loss": "nan", "epsilon": "", "p_c": "nan"}]])
def test_dqn_curves_of_an_empty_or_odd_log_are_still_a_picture(rows, tmp_path):
    _picture(dqn_curves(rows, tmp_path / "c.png"))
    _picture(dqn_curves(rows, tmp_path / "v.png", validation=[]))


def test_training_curve(tmp_path):
    rng = np.random.default_rng(1)
    history = [{"step": s, "loss": 2 / (1 + s / 50) + rng.normal(0, 0.02), "bce": 1 / (1 + s / 50),
                "triplet": 1 / (1 + s / 50)} for s in range(1, 501)]
    for r in history[99::100]:
        r["val"] = r["step"] / 500
    history[10]["loss"] = float("nan")                              # a diverged step is skipped
    img = _picture(training_curve(history, tmp_path / "t.png"), shape=(500, 900))
    assert _near(img, RED) > 200                                   # the loss
    assert _near(img, (44, 160, 44)) > 50                          # validation accuracy (tab:green)
    _picture(training_curve(history, tmp_path / "small.png", size=(640, 360)), shape=(360, 640))


@pytest.mark.parametrize("history", [[], [{"step": 1, "loss": float("nan")}], [{"step": 3, "loss": 0.5}]])
def test_training_curve_of_an_empty_history_is_still_a_picture(history, tmp_path):
    _picture(training_curve(history, tmp_path / "t.png"))


def test_pictures_from_threads_without_pyplot(tmp_path):
    errors = []

    def draw(k):
        try:
            dqn_curves(_log(200, seed=k), tmp_path / f"c{k}.png", 50)
        except Exception as exc:                                   # pragma: no cover - reported below
            errors.append(exc)

    threads = [threading.Thread(target=draw, args=(k,)) for k in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors and all(_picture(tmp_path / f"c{k}.png") is not None for k in range(3))
    code = ("import sys; from iosg_cli.train.plots import training_curve; "
            f"training_curve([{{'step': 1, 'loss': 1.0}}], {str(tmp_path / 'p.png')!r}); "
            "assert 'matplotlib.pyplot' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)
