"""Loading checkpoint folders safely: config.json with a type tag beside model.safetensors; no pickles."""

from __future__ import annotations

import json
from pathlib import Path

from iosg_cli.errors import IosgError

PICKLE_SUFFIXES = (".bin", ".pt", ".pth", ".pkl", ".ckpt")


def default_model(kind: str) -> str:
    """The zoo entry of ``kind`` that ships with iosg (``zoo:<kind>-default``), checked like any zoo entry."""
    return f"zoo:{kind}-default"


def load_checkpoint(path, kind: str, cls):
    """Build ``cls`` from ``path/config.json`` and load ``path/model.safetensors`` strictly."""
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    if str(path).startswith("zoo:"):
        from iosg_cli.zoo.resolve import resolve_model

        path = resolve_model(path)
    folder = Path(path)
    if folder.is_file():
        if folder.suffix in PICKLE_SUFFIXES:
            raise IosgError("pickle checkpoints are refused (loading them can run arbitrary code)", source=str(folder),
                            fix="convert the weights to model.safetensors beside a config.json")
        folder = folder.parent
    pointer = folder / "checkpoints" / "last"
    if pointer.is_file():          # a training run folder: its latest checkpoint
        folder = folder / "checkpoints" / pointer.read_text().strip()
    config_file, weights = folder / "config.json", folder / "model.safetensors"
    if not config_file.is_file():
        pickles = [p.name for p in folder.glob("*") if p.suffix in PICKLE_SUFFIXES] if folder.is_dir() else []
        fix = ("pickle files are refused; save the weights as model.safetensors" if pickles
               else f"give a checkpoint folder with config.json and model.safetensors")
        raise IosgError("config.json not found" + (f" (found {', '.join(pickles)})" if pickles else ""),
                        source=str(folder), fix=fix)
    try:
        config = json.loads(config_file.read_text())
    except json.JSONDecodeError as exc:
        raise IosgError(f"config.json is not valid JSON ({exc})", source=str(config_file),
                        fix="restore the checkpoint folder") from None
    if not isinstance(config, dict) or config.get("type") != kind:
        raise IosgError(f"checkpoint type is {config.get('type') if isinstance(config, dict) else None!r}, "
                        f"expected {kind!r}", source=str(config_file), field="type",
                        fix=f"pass a {kind} checkpoint")
    if not weights.is_file():
        raise IosgError("model.safetensors not found", source=str(folder),
                        fix="the folder must hold model.safetensors beside config.json")
    try:
        model = cls(**config)
    except (TypeError, ValueError) as exc:
        raise IosgError(f"config.json does not describe a valid {kind}: {exc}", source=str(config_file),
                        fix="restore the checkpoint's config.json") from None
    try:
        state = load_file(str(weights))
    except (SafetensorError, OSError, ValueError, RuntimeError) as exc:
        raise IosgError(f"model.safetensors is corrupted or truncated ({exc})", source=str(weights),
                        fix="download or copy the checkpoint again") from None
    try:
        model.load_state_dict(state, strict=True)
    except RuntimeError as exc:
        first = str(exc).strip().splitlines()
        detail = next((line.strip() for line in first if "size mismatch" in line or "Missing" in line
                       or "Unexpected" in line), first[0] if first else "")
        raise IosgError(f"weights do not fit the model in config.json: {detail}", source=str(weights),
                        fix="use the config.json the weights were saved with") from None
    model.eval()
    return model
