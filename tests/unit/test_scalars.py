"""ScalarLog: TensorBoard scalars of a training run in RUN/tensorboard/ (optional; off without tensorboard)."""

import math

import numpy as np
import pytest

from iosg_cli.errors import IosgError
from iosg_cli.train import scalars as scalars_module
from iosg_cli.train.scalars import ScalarLog, tensorboard_available


def _read(folder):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(folder))
    acc.Reload()
    return {tag: [(e.step, e.value) for e in acc.Scalars(tag)] for tag in acc.Tags()["scalars"]}


def test_scalars_are_written_and_read_back(tmp_path):
    pytest.importorskip("tensorboard")
    with ScalarLog(tmp_path) as log:
        assert log.enabled                                         # on by default when tensorboard is installed
        assert log.add(1, {"loss": 0.5, "epsilon": np.float32(0.25), "p_c": float("nan"), "stage": "s1",
                           "reward": "", "grasp_target": 1}) == 3      # NaN and text are skipped
        assert log.add(2, {"loss": 0.25, "epsilon": math.inf}) == 1
        log.add(2, {"grasp_auc": 0.75}, prefix="validation")
        log.flush()
    files = list((tmp_path / "tensorboard").glob("events.out.tfevents.*"))
    assert len(files) == 1
    got = _read(tmp_path / "tensorboard")
    assert set(got) == {"train/loss", "train/epsilon", "train/grasp_target", "validation/grasp_auc"}
    assert got["train/loss"] == [(1, 0.5), (2, 0.25)]
    assert got["train/epsilon"] == [(1, 0.25)]
    assert got["validation/grasp_auc"] == [(2, 0.75)]


def test_a_resumed_log_purges_the_steps_past_its_checkpoint(tmp_path):
    pytest.importorskip("tensorboard")
    with ScalarLog(tmp_path, enabled=True) as log:
        for step in range(1, 11):
            log.add(step, {"loss": 1.0})
    with ScalarLog(tmp_path, enabled=True, purge_step=6) as log:      # resumed from the checkpoint at step 5
        for step in range(6, 9):
            log.add(step, {"loss": 2.0})
    assert _read(tmp_path / "tensorboard")["train/loss"] == [(s, 1.0) for s in range(1, 6)] + \
        [(s, 2.0) for s in range(6, 9)]


def test_a_disabled_log_writes_nothing(tmp_path):
    with ScalarLog(tmp_path, enabled=False) as log:
        assert not log.enabled
        assert log.add(1, {"loss": 0.5}) == 0
        log.flush()
    log.close()
    assert list(tmp_path.iterdir()) == []


def test_nothing_but_non_finite_values_makes_no_folder(tmp_path):
    pytest.importorskip("tensorboard")
    with ScalarLog(tmp_path) as log:
        assert log.add(1, {"loss": float("nan"), "stage": "s1"}) == 0
    assert list(tmp_path.iterdir()) == []


def test_without_tensorboard_it_is_off_or_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setattr(scalars_module, "tensorboard_available", lambda: False)
    log = ScalarLog(tmp_path)
    assert not log.enabled and log.add(3, {"loss": 1.0}) == 0
    with pytest.raises(IosgError, match="tensorboard is not installed") as info:
        ScalarLog(tmp_path, enabled=True)
    assert "iosg[tensorboard]" in str(info.value)
    assert list(tmp_path.iterdir()) == []


def test_availability_matches_the_import():
    try:
        import torch.utils.tensorboard  # noqa: F401
        expected = True
    except ImportError:
        expected = False
    assert tensorboard_available() is expected
