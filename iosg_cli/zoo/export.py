"""Turning a training run into a zoo-ready folder (config, weights, model card, registry snippet).

The export never deletes what it did not write: an existing ``--out`` must be
missing or empty, or, with ``force``, a previous export (nothing but the four
export files, with a readable ``registry-entry.yaml``); a folder that is or
holds the input is always refused.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path

import yaml

from iosg_cli.errors import IosgError
from iosg_cli.fileio import current_umask, is_within
from iosg_cli.train.checkpoints import last_checkpoint
from iosg_cli.zoo.resolve import sha256_file


EXPORT_FILES = ("config.json", "model.safetensors", "README.md", "registry-entry.yaml")


def is_previous_export(folder: Path) -> bool:
    """True for a folder ``export_run`` wrote: only export files, and a registry snippet that parses as one."""
    entries = list(folder.iterdir())
    if not entries or any(e.name not in EXPORT_FILES or not e.is_file() or e.is_symlink() for e in entries):
        return False
    try:
        snippet = yaml.safe_load((folder / "registry-entry.yaml").read_text())
        models = snippet["models"]
        return len(models) == 1 and {"name", "kind", "files"} <= set(models[0])
    except (OSError, yaml.YAMLError, TypeError, KeyError):
        return False


def check_export_target(out: Path, inputs: list[Path], force: bool) -> bool:
    """Refuse an ``--out`` the export may not replace; True when it replaces a previous export."""
    target = out.expanduser().resolve()
    for item in inputs:
        if is_within(item.expanduser().resolve(), target):
            raise IosgError(f"{out} is or contains the input {item}", source="--out",
                            fix="export to a new folder outside the training run")
    if out.is_symlink():
        raise IosgError(f"{out} is a link", source="--out", fix="give a new folder for the export")
    if not out.exists():
        return False
    if not out.is_dir():
        raise IosgError(f"{out} is a file, not a folder", source="--out", fix="give a new folder for the export")
    if not any(out.iterdir()):
        return False
    if not force:
        raise IosgError(f"{out} exists and is not empty", source="--out",
                        fix="give a new folder, or add --force to replace a previous export there")
    if not is_previous_export(out):
        held = ", ".join(sorted(e.name for e in out.iterdir())[:5])
        raise IosgError(f"{out} is not a previous export (it holds {held}); --force only replaces a folder "
                        f"with nothing but {', '.join(EXPORT_FILES)}", source="--out",
                        fix="give a new folder for the export; iosg does not delete what it did not write")
    return True


def _move_into_place(tmp: Path, out: Path, replace: bool) -> None:
    """Rename the finished export to ``out``; a previous export there goes only once the new one is in place."""
    if not replace:
        if out.is_dir():
            out.rmdir()                         # empty (checked): rename needs the name free
        os.rename(tmp, out)
        return
    backup = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.previous-"))
    os.rename(out, backup / out.name)
    try:
        os.rename(tmp, out)
    except BaseException:
        os.rename(backup / out.name, out)
        backup.rmdir()
        raise
    shutil.rmtree(backup, ignore_errors=True)


def export_run(run_dir: str | Path, name: str, out: str | Path, license: str = "MIT", force: bool = False) -> Path:
    """Write a zoo-ready folder at ``out`` (see the module docstring for what may be replaced)."""
    run_dir, out = Path(run_dir), Path(out)
    ckpt = last_checkpoint(run_dir) if (run_dir / "checkpoints").is_dir() else run_dir
    if ckpt is None or not (ckpt / "config.json").is_file():
        raise IosgError("no checkpoint found", source=str(run_dir),
                        fix="give a training run folder (with checkpoints/last) or a checkpoint folder")
    replace = check_export_target(out, [run_dir, ckpt], force)
    config = json.loads((ckpt / "config.json").read_text())
    kind = config.get("type")
    from iosg_cli.models.checkpoint import load_checkpoint
    from iosg_cli.models.tsn import TSN

    classes = {"tsn": TSN}
    if kind not in classes:
        raise IosgError(f"cannot export checkpoints of type {kind!r}", source=str(ckpt / "config.json"),
                        fix=f"export one of: {', '.join(classes)}")
    load_checkpoint(ckpt, kind, classes[kind])          # refuse anything that would not load
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.export-"))   # a new folder of our own
        os.chmod(tmp, 0o777 & ~current_umask())   # an ordinary folder once in place, not mkdtemp's 0700
    except OSError as exc:
        raise IosgError(f"cannot create {out} ({exc.strerror or exc})", source="--out",
                        fix="choose a writable location for the export") from None
    try:
        _write_export(ckpt, run_dir, tmp, name, kind, license)
        _move_into_place(tmp, out, replace)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


def _write_export(ckpt: Path, run_dir: Path, tmp: Path, name: str, kind: str, license: str) -> None:
    for f in ("config.json", "model.safetensors"):
        shutil.copy2(ckpt / f, tmp / f)
    state = json.loads((ckpt / "trainer_state.json").read_text()) if (ckpt / "trainer_state.json").is_file() else {}
    run = json.loads((run_dir / "run.json").read_text()) if (run_dir / "run.json").is_file() else {}
    vals = [h for h in state.get("history", []) if "val" in h]
    metrics = {"step": state.get("step")} if state else {}
    if vals:
        metrics["validation_5way"] = round(vals[-1]["val"], 4)
    command = (f"iosg train-{kind} --data {run.get('data', 'DATA')} --run RUN --steps {state.get('step', 'N')}"
               f" --seed {run.get('train', {}).get('seed', 0)}")
    files = [{"path": f, "sha256": sha256_file(tmp / f)} for f in ("config.json", "model.safetensors")]
    entry = {"name": name, "kind": kind, "description": f"{kind} exported from {run_dir.name}", "files": files,
             "hub": {"repo_id": f"YOUR-ORG/{name}", "revision": "main"}, "license": license, "command": command,
             "metrics": metrics}
    card = [f"---\nlibrary_name: iosg\ntags: [iosg, {kind}]\nlicense: {license.lower()}\n---\n", f"# {name}\n",
            f"A `{kind}` checkpoint for iosg (config.json + model.safetensors).\n", "## Command\n",
            f"```bash\n{command}\n```\n", "## Metrics\n"] + [f"- {k}: {v}" for k, v in metrics.items()] + [
            "\n## Use\n", f"```bash\niosg eval-tsn --data DATA --model path/to/{name}\n```\n",
            "Publish with `huggingface-cli upload YOUR-ORG/" + name + " .` and add `registry-entry.yaml` to a registry.\n"]
    (tmp / "README.md").write_text("\n".join(card))
    (tmp / "registry-entry.yaml").write_text(yaml.safe_dump({"models": [entry]}, sort_keys=False))
