"""Reading train-dqn run folders in tests: the log without timings, the last checkpoint's DQN weights."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from safetensors.numpy import load_file


def log_rows(run: Path) -> list[dict]:
    with open(run / "log.csv", newline="") as handle:
        return [{k: v for k, v in r.items() if k != "seconds"} for r in csv.DictReader(handle)]


def last_checkpoint(run: Path) -> Path:
    return run / "checkpoints" / (run / "checkpoints" / "last").read_text().strip()


def last_weights(run: Path) -> dict:
    return load_file(str(last_checkpoint(run) / "dqn" / "model.safetensors"))


def same_weights(a: Path, b: Path) -> bool:
    """Whether two runs' last DQN weights are bit for bit the same."""
    wa, wb = last_weights(a), last_weights(b)
    return wa.keys() == wb.keys() and all(np.array_equal(wa[k], wb[k]) for k in wa)
