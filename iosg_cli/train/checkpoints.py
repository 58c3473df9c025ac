"""Run folders: checkpoints/<step>/ (model + optimizer + trainer state) and a ``last`` pointer.

Everything is safetensors or JSON: the optimizer's tensors and the torch RNG
state go to optimizer.safetensors, its scalars and the numpy RNG state to
trainer_state.json. Nothing is pickled.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path

import torch
from safetensors.torch import load_file, save_file

from iosg_cli.errors import IosgError
from iosg_cli.fileio import atomic_write_text, give_ordinary_modes


def optimizer_tensors(optimizer: torch.optim.Optimizer) -> tuple[dict, dict]:
    """An optimizer's state as (tensors for safetensors, JSON-able scalars)."""
    state = optimizer.state_dict()
    tensors, scalars = {}, {"param_groups": state["param_groups"], "state": {}}
    for idx, values in state["state"].items():
        scalars["state"][str(idx)] = {}
        for name, value in values.items():
            if torch.is_tensor(value):
                tensors[f"state.{idx}.{name}"] = value.detach().clone().contiguous()
            else:
                scalars["state"][str(idx)][name] = value
    return tensors, scalars


def save_run_checkpoint(run_dir: Path, step: int, save_model, optimizer, trainer_state: dict, keep: int = 3) -> Path:
    """Write checkpoints/<step>/ atomically (temp folder + rename), then point ``last`` at it."""
    ckpt_root = Path(run_dir) / "checkpoints"
    ckpt_root.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=ckpt_root, prefix=".tmp-"))
    try:
        save_model(tmp)
        tensors, scalars = optimizer_tensors(optimizer)
        tensors["rng.torch"] = torch.get_rng_state()
        save_file(tensors, str(tmp / "optimizer.safetensors"))
        # strict JSON: resume state is never rounded to null, so a non-finite number is a ValueError here
        (tmp / "trainer_state.json").write_text(json.dumps({**trainer_state, "optimizer": scalars}, indent=1,
                                                           allow_nan=False))
        give_ordinary_modes(tmp)          # mkdtemp makes 0700 and safetensors 0600: a plain mkdir / open()'s modes
        final = ckpt_root / f"{step:08d}"
        if final.exists():
            shutil.rmtree(final)
        os.replace(tmp, final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    atomic_write_text(ckpt_root / "last", final.name + "\n")
    steps = sorted(p for p in ckpt_root.iterdir() if p.is_dir() and p.name.isdigit())
    for old in steps[:-keep]:
        shutil.rmtree(old, ignore_errors=True)
    return final


def last_checkpoint(run_dir: Path) -> Path | None:
    pointer = Path(run_dir) / "checkpoints" / "last"
    if not pointer.is_file():
        return None
    folder = pointer.parent / pointer.read_text().strip()
    if not folder.is_dir():
        raise IosgError("the 'last' checkpoint pointer names a missing folder", source=str(pointer),
                        fix="delete the pointer to start over, or restore the checkpoint folder")
    return folder


def checkpoint_fix(folder: Path) -> str:
    """What to do about a damaged file of the checkpoint ``folder`` (an earlier checkpoint named when there is one)."""
    earlier = sorted(p.name for p in folder.parent.iterdir()
                     if p.is_dir() and p.name.isdigit() and p.name < folder.name)
    text = "restore the file from a backup"
    if earlier:
        text += (f", resume from the earlier checkpoint {earlier[-1]} (write {earlier[-1]} into "
                 f"{folder.parent / 'last'} and rerun the same command)")
    return text + ", or train into a new --run folder"


def damaged(path: Path, problem: str) -> IosgError:
    """The error for a file of a run checkpoint (``path`` lies in checkpoints/<step>/) that cannot be used."""
    folder = Path(path).parent
    while not folder.name.isdigit() and folder.parent != folder:
        folder = folder.parent
    return IosgError(f"the checkpoint file is {problem}", source=str(path), fix=checkpoint_fix(folder))


def read_tensors(path: Path) -> dict:
    """A checkpoint's safetensors file; a missing or damaged one is a clear error."""
    from safetensors import SafetensorError

    if not Path(path).is_file():
        raise damaged(path, "missing")
    try:
        return load_file(str(path))
    except (SafetensorError, OSError, ValueError) as exc:
        raise damaged(path, f"truncated or corrupt ({exc})") from None


def read_state(path: Path) -> dict:
    """A checkpoint's JSON file (a JSON object); a missing or damaged one is a clear error."""
    if not Path(path).is_file():
        raise damaged(path, "missing")
    try:
        state = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise damaged(path, f"not valid JSON ({exc})") from None
    if not isinstance(state, dict):
        raise damaged(path, f"a JSON {type(state).__name__}, not an object")
    return state


def restore_optimizer(folder: Path, optimizer: torch.optim.Optimizer) -> dict:
    """Load optimizer and RNG state; returns the trainer state (step, numpy RNG, history)."""
    state = read_state(folder / "trainer_state.json")
    tensors = read_tensors(folder / "optimizer.safetensors")
    if "optimizer" not in state:
        raise damaged(folder / "trainer_state.json", "incomplete: it lacks 'optimizer'")
    if "rng.torch" not in tensors:
        raise damaged(folder / "optimizer.safetensors", "incomplete: it lacks 'rng.torch'")
    restore_optimizer_state(optimizer, tensors, state.pop("optimizer"), folder / "optimizer.safetensors",
                            folder / "trainer_state.json")
    try:
        torch.set_rng_state(tensors["rng.torch"])
    except (RuntimeError, TypeError) as exc:
        raise damaged(folder / "optimizer.safetensors", f"damaged: 'rng.torch' is no RNG state ({exc})") from None
    return state


def restore_optimizer_state(optimizer: torch.optim.Optimizer, tensors: dict, scalars, tensor_file: Path,
                            scalar_file: Path) -> None:
    """``load_optimizer_state``, with state that does not fit the optimizer named as the damaged files."""
    try:
        load_optimizer_state(optimizer, tensors, scalars)
        _check_shapes(optimizer)
    except (KeyError, TypeError, ValueError, IndexError, AttributeError, RuntimeError) as exc:
        raise damaged(tensor_file, f"not the optimizer state of this model, or {scalar_file.name} is damaged "
                                   f"({type(exc).__name__}: {exc})") from None


def _check_shapes(optimizer: torch.optim.Optimizer) -> None:
    """Every per-parameter tensor of the optimizer's state (Adam's moments) has its parameter's shape."""
    params = [p for group in optimizer.param_groups for p in group["params"]]
    for param in params:
        for name, value in optimizer.state.get(param, {}).items():
            if torch.is_tensor(value) and value.dim() > 0 and value.shape != param.shape:
                raise ValueError(f"{name} has shape {tuple(value.shape)}, its parameter {tuple(param.shape)}")


def load_optimizer_state(optimizer: torch.optim.Optimizer, tensors: dict, scalars: dict) -> None:
    """The inverse of ``optimizer_tensors``."""
    opt_state = {"param_groups": scalars["param_groups"], "state": {}}
    for idx, values in scalars["state"].items():
        opt_state["state"][int(idx)] = dict(values)
    for key, value in tensors.items():
        if key.startswith("state."):
            _, idx, name = key.split(".", 2)
            opt_state["state"].setdefault(int(idx), {})[name] = value
    optimizer.load_state_dict(opt_state)


def read_rows(path: Path) -> list[dict]:
    """The rows of a run's CSV file (log.csv, validation.csv) as dicts of strings; [] when there is none."""
    import csv

    if not Path(path).is_file():
        return []
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def write_rows(path: Path, fields, rows: list[dict]) -> None:
    """A run's CSV file written atomically: a header of ``fields``, then ``rows`` (other keys ignored)."""
    import csv
    import io

    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(fields), extrasaction="ignore")
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(path, buf.getvalue())


def upgrade_header(path: Path, fields) -> None:
    """A run's CSV file rewritten with ``fields`` as its header when it was written with fewer or in
    another order (columns added later start empty); a file with columns of its own is left as it is."""
    import csv

    with open(path, newline="") as handle:
        header = next(csv.reader(handle), [])
    if list(header) != list(fields) and set(header) <= set(fields):
        write_rows(path, fields, read_rows(path))


def truncate_rows(path: Path, fields, iteration: int) -> None:
    """Drop the rows of a run's CSV file past ``iteration`` (an interrupted run's, after its last checkpoint)."""
    rows = read_rows(path)
    kept = [r for r in rows if int(r["iteration"]) <= iteration]
    if len(kept) != len(rows):
        write_rows(path, fields, kept)
