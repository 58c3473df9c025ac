"""Compact copies of a ``train-dqn`` run, small enough to keep in version control, and resumable.

``compact_run(RUN, OUT)`` copies what a run needs to go on: its marker (config and seed), log.csv,
validation.csv, the recorded coordinator grasps and the last checkpoint without its replay buffer
and label store (the bulk: 0.3 MB a state). ``iosg train-dqn --run OUT`` then resumes from it:
models, optimisers, RNG states, schedule and recorded grasps are as they were; the replay and the
label store start empty (``COMPACT_MARKER`` in the checkpoint says so), so the continued run is not
bit-identical to an uninterrupted one.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from iosg_cli.errors import IosgError
from iosg_cli.fileio import atomic_write_json, atomic_write_text

COMPACT_MARKER = "compact.json"
LEFT_OUT = ("replay.npz", "labels.npz")


def compact_run(run_dir: str | Path, out_dir: str | Path) -> Path:
    """Write the compact copy of ``run_dir`` into the new (or empty) folder ``out_dir``."""
    from iosg_cli.train.checkpoints import last_checkpoint
    from iosg_cli.train.dqn import RUN_MARKER

    run, out = Path(run_dir), Path(out_dir)
    if not (run / RUN_MARKER).is_file():
        raise IosgError("not a train-dqn run folder", source=str(run), fix="give the --run folder of iosg train-dqn")
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise IosgError("the output folder exists and is not empty", source=str(out), fix="give a new or empty folder")
    folder = last_checkpoint(run)
    if folder is None:
        raise IosgError("the run has no checkpoint yet", source=str(run), fix="train until its first checkpoint")
    tmp = out.with_name(out.name + ".partial")
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    try:
        for name in (RUN_MARKER, "log.csv", "validation.csv", "curves.png"):
            if (run / name).is_file():
                shutil.copy2(run / name, tmp / name)
        if (run / "coordinator").is_dir():
            shutil.copytree(run / "coordinator", tmp / "coordinator")
        target = tmp / "checkpoints" / folder.name
        shutil.copytree(folder, target, ignore=shutil.ignore_patterns(*LEFT_OUT))
        atomic_write_json(target / COMPACT_MARKER, {"from": str(run.resolve()), "left_out": list(LEFT_OUT),
                                                    "note": "replay buffer and label store start empty on resume"})
        atomic_write_text(tmp / "checkpoints" / "last", folder.name + "\n")
        if out.exists():
            out.rmdir()
        tmp.rename(out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


def is_compact(folder: Path) -> bool:
    return (Path(folder) / COMPACT_MARKER).is_file()
