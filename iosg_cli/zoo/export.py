"""Turning a training run into a zoo-ready folder (config, weights, model card, registry snippet)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import yaml

from iosg_cli.errors import IosgError
from iosg_cli.train.checkpoints import last_checkpoint
from iosg_cli.zoo.resolve import sha256_file


def export_run(run_dir: str | Path, name: str, out: str | Path, license: str = "MIT") -> Path:
    run_dir, out = Path(run_dir), Path(out)
    ckpt = last_checkpoint(run_dir) if (run_dir / "checkpoints").is_dir() else run_dir
    if ckpt is None or not (ckpt / "config.json").is_file():
        raise IosgError("no checkpoint found", source=str(run_dir),
                        fix="give a training run folder (with checkpoints/last) or a checkpoint folder")
    config = json.loads((ckpt / "config.json").read_text())
    kind = config.get("type")
    from iosg_cli.models.checkpoint import load_checkpoint
    from iosg_cli.models.tsn import TSN

    classes = {"tsn": TSN}
    if kind not in classes:
        raise IosgError(f"cannot export checkpoints of type {kind!r}", source=str(ckpt / "config.json"),
                        fix=f"export one of: {', '.join(classes)}")
    load_checkpoint(ckpt, kind, classes[kind])          # refuse anything that would not load
    tmp = out.parent / f".{out.name}.tmp"
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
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
    if out.exists():
        shutil.rmtree(out)
    tmp.rename(out)
    return out
