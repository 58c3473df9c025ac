"""Run folders in tests: a train-dqn log without timings, the last checkpoint's DQN weights, a folder's files,
and another process holding a folder's lock."""

from __future__ import annotations

import csv
import subprocess
import sys
from contextlib import contextmanager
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


def tree(folder: Path) -> dict:
    """Every file below ``folder`` with its bytes (folders as None): to check that nothing changed."""
    folder = Path(folder)
    return {str(p.relative_to(folder)): p.read_bytes() if p.is_file() else None for p in sorted(folder.rglob("*"))}


HOLD = ("import sys; from iosg_cli.run_lock import folder_lock; lock = folder_lock(sys.argv[1], sys.argv[2]); "
        "lock.__enter__(); print('held', flush=True); sys.stdin.read()")


@contextmanager
def held_lock(folder: Path, command: str = "train-dqn"):
    """Another process holding ``folder``'s lock (``iosg_cli.run_lock``) for the block; yields it (a Popen)."""
    proc = subprocess.Popen([sys.executable, "-c", HOLD, str(folder), command], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "held"
        yield proc
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
