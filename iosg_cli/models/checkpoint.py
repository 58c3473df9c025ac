"""Loading checkpoint folders safely: config.json with a type tag beside model.safetensors; no pickles."""

from __future__ import annotations

import json
from pathlib import Path

from iosg_cli.errors import IosgError
from iosg_cli.models.config_checks import ConfigFieldError

PICKLE_SUFFIXES = (".bin", ".pt", ".pth", ".pkl", ".ckpt")


def default_model(kind: str) -> str:
    """The zoo entry of ``kind`` that ships with iosg (``zoo:<kind>-default``), checked like any zoo entry."""
    return f"zoo:{kind}-default"


def run_checkpoint(folder: Path) -> Path:
    """The latest checkpoint of a training run folder (the one its checkpoints/last names), else ``folder``."""
    pointer = folder / "checkpoints" / "last"
    return folder / "checkpoints" / pointer.read_text().strip() if pointer.is_file() else folder


def read_config(config_file: Path):
    """The parsed config.json; unreadable, non-UTF-8 or invalid JSON is one IosgError naming the file."""
    try:
        return json.loads(config_file.read_bytes().decode("utf-8"))
    except (ValueError, RecursionError) as exc:     # JSONDecodeError, UnicodeDecodeError, huge integers
        raise IosgError(f"config.json is not valid JSON ({type(exc).__name__}: {exc})", source=str(config_file),
                        fix="restore the checkpoint folder") from None
    except OSError as exc:
        raise IosgError(f"config.json cannot be read ({exc.strerror or exc})", source=str(config_file),
                        fix="check the file's permissions, or restore the checkpoint folder") from None


def _build(cls, config: dict, kind: str, config_file: Path):
    """``cls(**config)``; a bad value becomes an IosgError naming config.json, the field and the fix."""
    try:
        return cls(**config)
    except ConfigFieldError as exc:
        raise IosgError(f"{exc.problem}, so the file does not describe a valid {kind}", source=str(config_file),
                        field=exc.field, fix=f"{exc.fix} (the value the weights were saved with), "
                                             f"or restore the checkpoint's config.json") from None
    except (TypeError, ValueError, RuntimeError, OverflowError, MemoryError) as exc:
        raise IosgError(f"config.json does not describe a valid {kind}: {type(exc).__name__}: {exc}",
                        source=str(config_file), fix="restore the checkpoint's config.json") from None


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
    folder = run_checkpoint(folder)
    config_file, weights = folder / "config.json", folder / "model.safetensors"
    if not config_file.is_file():
        pickles = [p.name for p in folder.glob("*") if p.suffix in PICKLE_SUFFIXES] if folder.is_dir() else []
        fix = ("pickle files are refused; save the weights as model.safetensors" if pickles
               else "give a checkpoint folder with config.json and model.safetensors")
        raise IosgError("config.json not found" + (f" (found {', '.join(pickles)})" if pickles else ""),
                        source=str(folder), fix=fix)
    config = read_config(config_file)
    if not isinstance(config, dict) or config.get("type") != kind:
        raise IosgError(f"checkpoint type is {config.get('type') if isinstance(config, dict) else None!r}, "
                        f"expected {kind!r}", source=str(config_file), field="type",
                        fix=f"pass a {kind} checkpoint")
    if not weights.is_file():
        raise IosgError("model.safetensors not found", source=str(folder),
                        fix="the folder must hold model.safetensors beside config.json")
    model = _build(cls, config, kind, config_file)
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
