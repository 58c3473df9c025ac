"""The output folder of ``iosg train-classifiers``: checkpoints, ROC pictures, held-out scores, metrics.json.

An existing ``--out`` must be missing or empty, or, with ``force``, a previous
output of this command (nothing but its entries, and a metrics.json naming the
command); a folder that is, holds or lies inside the data folder is refused.
The new output is written in a fresh folder beside ``--out`` and renamed into
place, so it appears whole or not at all. Importing this module does not load torch.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from iosg_cli.errors import IosgError
from iosg_cli.fileio import (check_replaceable_folder, discard_folder, give_ordinary_modes, is_within, json_text,
                             missing_folders, move_folder_into_place, new_folder_beside)
from iosg_cli.models.bundle import BUNDLE_FOLDERS as FOLDERS, VARIANTS


METRICS_FILE = "metrics.json"
OUTPUT_ENTRIES = {*FOLDERS.values(), METRICS_FILE, *(f"roc-{v}.png" for v in VARIANTS),
                  *(f"validation-{v}.npz" for v in VARIANTS)}
ARRAYS = ("val_scores", "val_labels")
COMMAND = "train-classifiers"


def is_previous_output(folder: Path) -> bool:
    """True for a folder ``write_outputs`` made: only its entries, and its metrics.json naming the command."""
    entries = list(folder.iterdir())
    if not entries or any(e.name not in OUTPUT_ENTRIES or e.is_symlink() for e in entries):
        return False
    try:
        return json.loads((folder / METRICS_FILE).read_text()).get("command") == COMMAND
    except (OSError, ValueError, AttributeError):
        return False


def check_output_folder(out: Path, inputs: list[Path], force: bool) -> bool:
    """Refuse an ``--out`` this command may not write; True when it replaces a previous output."""
    target = out.expanduser().resolve()
    for item in inputs:
        source = Path(item).expanduser().resolve()
        if is_within(target, source) or is_within(source, target):
            raise IosgError(f"{out} is, holds or lies inside the data folder {item}", source="--out",
                            fix="write the classifiers to a new folder outside the training run")
    return check_replaceable_folder(out, force, is_previous_output, "train-classifiers output",
                                    "train-classifiers output", "give a new folder")


def write_outputs(out: Path, results: dict, meta: dict, replace: bool) -> dict:
    """OUT/coordinator/ (f_a) and OUT/gti-coordinator/ checkpoints, roc-<variant>.png and
    validation-<variant>.npz (scores, labels of the validation part) and metrics.json, written in a new
    folder renamed into place."""
    from iosg_cli.evaluation.roc import roc_figure
    from iosg_cli.models.coordinator import save_coordinator

    made = missing_folders(out)
    tmp = new_folder_beside(out, "train")
    report = {"command": COMMAND, **meta, "results": {}}
    try:
        for variant, (model, metrics) in results.items():
            save_coordinator(model, tmp / FOLDERS[variant])
            roc_figure(metrics["val_scores"], metrics["val_labels"], tmp / f"roc-{variant}.png",
                       tau=model.config.tau, title=f"{variant}, validation part")
            np.savez_compressed(tmp / f"validation-{variant}.npz", scores=metrics["val_scores"],
                                labels=metrics["val_labels"])
            report["results"][variant] = {k: v for k, v in metrics.items() if k not in ARRAYS}
        (tmp / METRICS_FILE).write_text(json_text(report))
        give_ordinary_modes(tmp)             # ordinary modes (the checkpoint writer makes some files 0600)
        move_folder_into_place(tmp, out, replace)
    except BaseException:
        discard_folder(tmp, made)
        raise
    return report
