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
        (tmp / "trainer_state.json").write_text(json.dumps({**trainer_state, "optimizer": scalars}, indent=1))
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


def restore_optimizer(folder: Path, optimizer: torch.optim.Optimizer) -> dict:
    """Load optimizer and RNG state; returns the trainer state (step, numpy RNG, history)."""
    state = json.loads((folder / "trainer_state.json").read_text())
    tensors = load_file(str(folder / "optimizer.safetensors"))
    load_optimizer_state(optimizer, tensors, state.pop("optimizer"))
    torch.set_rng_state(tensors["rng.torch"])
    return state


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
