"""Turning a training run into a zoo-ready folder (weights, model card, registry snippet).

Two layouts: a TSN checkpoint (``config.json`` + ``model.safetensors``) and a
``train-dqn`` bundle (``dqn/``, and ``coordinator/`` / ``gti-coordinator/`` when
trained, each ``config.json`` + ``model.safetensors``, plus the run's
``curves.png``); the trainer's files (target network, optimisers, replay) never go.
Every checkpoint is loaded before anything is written.

The export never deletes what it did not write: an existing ``--out`` must be
missing or empty, or, with ``force``, a previous export (nothing but the export's
own files, with a readable ``registry-entry.yaml``); a folder that is or holds
the input is always refused.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import yaml

from iosg_cli.errors import IosgError
from iosg_cli.fileio import (check_replaceable_folder, discard_folder, is_within, missing_folders,
                             move_folder_into_place, new_folder_beside, remove_empty_folders)
from iosg_cli.models.bundle import PART_KINDS
from iosg_cli.train.checkpoints import last_checkpoint
from iosg_cli.zoo.resolve import sha256_file

EXPORT_FILES = ("config.json", "model.safetensors", "README.md", "registry-entry.yaml")
WEIGHT_FILES = ("config.json", "model.safetensors")
BUNDLE_PARTS = PART_KINDS      # sub-checkpoint folder of a bundle -> (checkpoint type, coordinator variant or None)
BUNDLE_FILES = ("README.md", "registry-entry.yaml", "curves.png")
NAME = re.compile(r"^[a-z0-9][a-z0-9._-]*$")


def _plain_file(path: Path) -> bool:
    return path.is_file() and not path.is_symlink()


def _is_bundle_layout(entries: list[Path]) -> bool:
    for e in entries:
        if e.name in BUNDLE_PARTS and e.is_dir() and not e.is_symlink():
            inner = list(e.iterdir())
            if not inner or any(p.name not in WEIGHT_FILES or not _plain_file(p) for p in inner):
                return False
        elif e.name not in BUNDLE_FILES or not _plain_file(e):
            return False
    return True


def is_previous_export(folder: Path) -> bool:
    """True for a folder ``export_run`` wrote: only export files, and a registry snippet that parses as one."""
    entries = list(folder.iterdir())
    tsn = bool(entries) and all(e.name in EXPORT_FILES and _plain_file(e) for e in entries)
    if not tsn and not (entries and _is_bundle_layout(entries)):
        return False
    try:
        snippet = yaml.safe_load((folder / "registry-entry.yaml").read_text())
        models = snippet["models"]
        return (len(models) == 1 and {"name", "kind", "files"} <= set(models[0])
                and (models[0]["kind"] == "bundle") == (not tsn))
    except (OSError, yaml.YAMLError, TypeError, KeyError):
        return False


def check_export_target(out: Path, inputs: list[Path], force: bool) -> bool:
    """Refuse an ``--out`` the export may not replace; True when it replaces a previous export."""
    target = out.expanduser().resolve()
    for item in inputs:
        if is_within(item.expanduser().resolve(), target):
            raise IosgError(f"{out} is or contains the input {item}", source="--out",
                            fix="export to a new folder outside the training run")
    return check_replaceable_folder(
        out, force, is_previous_export, "export there", "export", "give a new folder for the export",
        detail=f"; --force only replaces a folder with nothing but {', '.join(EXPORT_FILES)} (or a bundle's "
               f"{', '.join(BUNDLE_PARTS)}/, {', '.join(BUNDLE_FILES)})")


def export_run(run_dir: str | Path, name: str, out: str | Path, license: str = "MIT", force: bool = False,
               coordinators: str | Path | None = None) -> Path:
    """Write a zoo-ready folder at ``out`` (see the module docstring for what may be replaced).

    ``coordinators``: a ``train-classifiers`` output whose coordinator/ and gti-coordinator/ (with the
    tau chosen by ROC) replace the run's own in a bundle.
    """
    run_dir, out = Path(run_dir), Path(out)
    coordinators = Path(coordinators) if coordinators else None
    if not NAME.match(name):
        raise IosgError(f"bad name {name!r}", source="--name",
                        fix="use lower-case letters, digits, '.', '_' and '-' (a zoo name)")
    ckpt = last_checkpoint(run_dir) if (run_dir / "checkpoints").is_dir() else run_dir
    if ckpt is not None and (ckpt / "dqn").is_dir():
        inputs = [run_dir, ckpt] + ([coordinators] if coordinators else [])
        return _export(out, inputs, force,
                       lambda tmp: _write_bundle(ckpt, run_dir, tmp, name, license, coordinators),
                       lambda: _check_bundle(ckpt, run_dir, coordinators))
    if coordinators is not None:
        raise IosgError("--coordinators goes with a train-dqn run or checkpoint", source="--coordinators",
                        fix="export a train-dqn run, or leave --coordinators out")
    if ckpt is None or not (ckpt / "config.json").is_file():
        raise IosgError("no checkpoint found", source=str(run_dir),
                        fix="give a training run folder (with checkpoints/last), a checkpoint folder, or a "
                            "train-dqn checkpoints/<iteration>/ folder (with dqn/)")
    kind = _tsn_kind(ckpt)
    return _export(out, [run_dir, ckpt], force, lambda tmp: _write_export(ckpt, run_dir, tmp, name, kind, license),
                   lambda: _check_tsn(ckpt))


def _tsn_kind(ckpt: Path) -> str:
    try:
        config = json.loads((ckpt / "config.json").read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise IosgError(f"config.json is not readable JSON ({exc})", source=str(ckpt / "config.json"),
                        fix="restore the checkpoint folder") from None
    kind = config.get("type") if isinstance(config, dict) else None
    if kind != "tsn":
        raise IosgError(f"cannot export checkpoints of type {kind!r}", source=str(ckpt / "config.json"),
                        fix="export a tsn checkpoint, or a train-dqn run / checkpoints/<iteration>/ folder")
    return kind


def _check_tsn(ckpt: Path) -> None:
    from iosg_cli.models.checkpoint import load_checkpoint
    from iosg_cli.models.tsn import TSN

    load_checkpoint(ckpt, "tsn", TSN)          # refuse anything that would not load


def _export(out: Path, inputs: list[Path], force: bool, write, check) -> Path:
    """Check ``out`` and the input, write into a new temporary folder beside ``out``, then rename it into place."""
    replace = check_export_target(out, inputs, force)
    check()
    made = missing_folders(out)
    try:
        tmp = new_folder_beside(out, "export")          # a new folder of our own, with an ordinary mode
    except OSError as exc:
        remove_empty_folders(made)
        raise IosgError(f"cannot create {out} ({exc.strerror or exc})", source="--out",
                        fix="choose a writable location for the export") from None
    try:
        write(tmp)
        move_folder_into_place(tmp, out, replace)
    except OSError as exc:          # e.g. a still-training run dropped the checkpoint while it was copied
        discard_folder(tmp, made)
        raise IosgError(f"the export failed and was not written ({exc.strerror or exc}: {exc.filename})",
                        source="--out", fix="check free space and permissions; export a checkpoint the run keeps, "
                                            "or wait until it stops training") from None
    except BaseException:
        discard_folder(tmp, made)
        raise
    return out


def _write_export(ckpt: Path, run_dir: Path, tmp: Path, name: str, kind: str, license: str) -> None:
    for f in WEIGHT_FILES:                     # new files: the umask's mode, not the checkpoint's
        shutil.copyfile(ckpt / f, tmp / f)
    state = json.loads((ckpt / "trainer_state.json").read_text()) if (ckpt / "trainer_state.json").is_file() else {}
    run = json.loads((run_dir / "run.json").read_text()) if (run_dir / "run.json").is_file() else {}
    vals = [h for h in state.get("history", []) if "val" in h]
    metrics = {"step": state.get("step")} if state else {}
    if vals:
        metrics["validation_5way"] = round(vals[-1]["val"], 4)
    command = (f"iosg train-{kind} --data {run.get('data', 'DATA')} --run RUN --steps {state.get('step', 'N')}"
               f" --seed {run.get('train', {}).get('seed', 0)}")
    files = [{"path": f, "sha256": sha256_file(tmp / f)} for f in WEIGHT_FILES]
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


# ------------------------------------------------------------------ train-dqn bundles
def _bundle_run(ckpt: Path, run_dir: Path) -> Path:
    """The train-dqn run folder a bundle checkpoint belongs to (it holds iosg-run.json)."""
    from iosg_cli.train.dqn import RUN_MARKER

    run = run_dir if ckpt != run_dir else ckpt.parent.parent
    if ckpt.parent.name != "checkpoints" or not (run / RUN_MARKER).is_file():
        raise IosgError(f"no {RUN_MARKER} beside this checkpoint, so the model card could not say how it was "
                        "trained", source=str(run_dir),
                        fix="give a train-dqn run folder or one of its checkpoints/<iteration>/ folders")
    return run


def _run_record(run: Path) -> tuple[int, dict]:
    """(seed, config dict) recorded by ``iosg train-dqn`` in RUN/iosg-run.json."""
    from iosg_cli.train.dqn import RUN_MARKER
    from iosg_cli.train.dqn_config import config_from_dict

    marker = run / RUN_MARKER
    try:
        recorded = json.loads(marker.read_text())
        if recorded.get("kind") != "train-dqn":
            raise ValueError(f"kind is {recorded.get('kind')!r}, not 'train-dqn'")
        seed, config = int(recorded["seed"]), config_from_dict(recorded["config"], str(marker)).to_dict()
    except (OSError, json.JSONDecodeError, AttributeError, KeyError, TypeError, ValueError) as exc:
        raise IosgError(f"the run's {RUN_MARKER} is damaged ({exc})", source=str(marker),
                        fix="restore it; iosg train-dqn writes it when a run starts") from None
    return seed, json.loads(json.dumps(config))


def _part_folder(ckpt: Path, part: str, coordinators: Path | None) -> Path:
    return coordinators / part if coordinators is not None and part != "dqn" else ckpt / part


def _retrain_record(coordinators: Path) -> dict:
    """The metrics.json of a train-classifiers output (its command, data and results)."""
    path = coordinators / "metrics.json"
    try:
        report = json.loads(path.read_text())
        if report.get("command") != "train-classifiers":
            raise ValueError(f"command is {report.get('command')!r}")
    except (OSError, json.JSONDecodeError, AttributeError, ValueError) as exc:
        raise IosgError(f"not a train-classifiers output ({exc})", source=str(path),
                        fix="give the --out folder of 'iosg train-classifiers --kind coordinator'") from None
    return report


def _check_bundle(ckpt: Path, run_dir: Path, coordinators: Path | None = None) -> None:
    """Load every sub-checkpoint (and the run record) so that a broken one is refused before anything is written."""
    from iosg_cli.models.checkpoint import load_checkpoint
    from iosg_cli.models.coordinator import CoordinatorModel
    from iosg_cli.models.dqn import DQNModel

    _run_record(_bundle_run(ckpt, run_dir))
    if coordinators is not None:
        _retrain_record(coordinators)
    classes = {"iosg-dqn": DQNModel, "iosg-coordinator": CoordinatorModel}
    for part, (kind, variant) in BUNDLE_PARTS.items():
        folder = _part_folder(ckpt, part, coordinators)
        if part != "dqn" and not folder.exists():
            continue
        for f in WEIGHT_FILES:
            if not _plain_file(folder / f):
                raise IosgError(f"{f} not found (or not a plain file)", source=str(folder),
                                fix=f"restore {part}/ of the checkpoint, or export another checkpoints/<iteration>/")
        model = load_checkpoint(folder, kind, classes[kind])
        if variant is not None and model.config.variant != variant:
            raise IosgError(f"{part}/ holds a {model.config.variant!r} coordinator, expected {variant!r}",
                            source=str(folder / "config.json"), field="variant",
                            fix=f"put the {variant} coordinator in {part}/")


def _iteration(ckpt: Path) -> int | None:
    try:
        return int(json.loads((ckpt / "trainer_state.json").read_text())["iteration"])
    except (OSError, json.JSONDecodeError, KeyError, TypeError, ValueError):
        return int(ckpt.name) if ckpt.name.isdigit() else None


def _summary_metrics(run: Path, iteration: int | None) -> tuple[dict, str]:
    """(metrics, note): RUN/summary.json's numbers when they describe this checkpoint's iteration."""
    path = run / "summary.json"
    try:
        summary = json.loads(path.read_text()) if path.is_file() else None
    except (OSError, json.JSONDecodeError):
        summary = None
    metrics = {"iteration": iteration}
    if not isinstance(summary, dict):
        return metrics, "The run has no readable summary.json (iosg train-dqn writes it when it stops)."
    if summary.get("iterations") != iteration:
        return metrics, (f"The run's summary.json describes iteration {summary.get('iterations')}, not this "
                         "checkpoint's, so its numbers are not shown.")
    for key, value in summary.items():
        if key != "iterations" and value is not None:
            metrics[key] = round(value, 4) if isinstance(value, float) else value
    return metrics, ("From the run's summary.json (`target_grasp_rate_last_200`: the target held in the last "
                     "200 grasps).")


def _write_bundle(ckpt: Path, run_dir: Path, tmp: Path, name: str, license: str,
                  coordinators: Path | None = None) -> None:
    from iosg_cli.train.dqn_config import load_config

    run = _bundle_run(ckpt, run_dir)
    seed, config = _run_record(run)
    parts = [p for p in BUNDLE_PARTS if _part_folder(ckpt, p, coordinators).is_dir()]
    files = []
    for part in parts:
        (tmp / part).mkdir()
        for f in WEIGHT_FILES:                                     # new files: the umask's mode, not the run's
            shutil.copyfile(_part_folder(ckpt, part, coordinators) / f, tmp / part / f)
            files.append({"path": f"{part}/{f}", "sha256": sha256_file(tmp / part / f)})
    curves = _plain_file(run / "curves.png")
    if curves:
        shutil.copyfile(run / "curves.png", tmp / "curves.png")
    iteration = _iteration(ckpt)
    custom = config != json.loads(json.dumps(load_config().to_dict()))
    command = f"iosg train-dqn --run RUN --seed {seed}" + (" --config train-config.yaml" if custom else "")
    metrics, note = _summary_metrics(run, iteration)
    retrain = _retrain_record(coordinators) if coordinators is not None else None
    if retrain is not None:
        command += (f" && iosg train-classifiers --kind coordinator --data RUN --out COORDINATORS --seed "
                    f"{retrain.get('train_config', {}).get('seed', 0)}")
        for variant, res in retrain.get("results", {}).items():
            for key in ("val_auc", "tau"):
                if isinstance(res.get(key), (int, float)):
                    metrics[f"{variant}_coordinator_{key}"] = round(float(res[key]), 4)
        metrics["coordinator_grasps"] = retrain.get("grasps")
    total = sum(int(s.get("iterations", 0)) for s in config.get("stages", []))
    coords = [p for p in parts if p != "dqn"]
    entry = {"name": name, "kind": "bundle",
             "description": f"push-grasp DQN{' + ' + ', '.join(coords) if coords else ''} from train-dqn run "
                            f"{run.name}, iteration {iteration}",
             "files": files, "hub": {"repo_id": f"YOUR-ORG/{name}", "revision": "main"}, "license": license,
             "command": command, "metrics": metrics}
    what = {"dqn": "`dqn/`: the push/grasp DQN (Q-maps over all rotations)",
            "coordinator": "`coordinator/`: IOSG's f_a (five features + depth crop m_t -> p_c)",
            "gti-coordinator": "`gti-coordinator/`: GTI's MLP over the five features"}
    card = [f"---\nlibrary_name: iosg\ntags: [iosg, push-grasp, dqn, coordinator]\nlicense: {license.lower()}\n---\n",
            f"# {name}\n",
            "A push-grasp coordination bundle for iosg; each folder holds config.json + model.safetensors:\n"]
    card += [f"- {what[p]}" for p in parts]
    card += ["", "## Command\n", f"```bash\n{command}\n```\n",
             f"This is the run's checkpoint at iteration {iteration} of the config's {total} "
             f"(`RUN/checkpoints/{ckpt.name}/`)" + (
                 "; the coordinators were retrained from the run's recorded grasps by `iosg train-classifiers`, "
                 "with tau chosen by ROC on its held-out part." if retrain is not None else ".")]
    if custom:
        card += ["", "`train-config.yaml` (the run's training config; it differs from the shipped default):\n",
                 f"```yaml\n{yaml.safe_dump(config, sort_keys=False)}```"]
    card += ["", "## Metrics\n", note, ""] + [f"- {k}: {v}" for k, v in metrics.items()]
    if curves:
        card += ["", "![training curves](curves.png)"]
    card += ["", "## Use\n"]
    if coords:
        use = [f"iosg eval coordination --policy {'iosg' if p == 'coordinator' else 'gti'}-coordinator "
               f"--model zoo:{name}" for p in coords]
        card += ["```bash\n" + "\n".join(use) + "\n```\n",
                 f"`--model path/to/{name}` works too. In Python: `from iosg_cli.policy.coordinator import "
                 f"load_bundle; dqn, coordinator = load_bundle('zoo:{name}', '{coords[0]}')`.\n"]
    else:
        card += ["The run trained no coordinator yet, so the bundle holds the DQN only. In Python: "
                 f"`from iosg_cli.policy.coordinator import load_bundle; dqn, _ = load_bundle('zoo:{name}', None)`.\n"]
    card += [f"Publish with `huggingface-cli upload YOUR-ORG/{name} .` and add `registry-entry.yaml` to a registry "
             "(`IOSG_ZOO_REGISTRY`).\n"]
    (tmp / "README.md").write_text("\n".join(card))
    (tmp / "registry-entry.yaml").write_text(yaml.safe_dump({"models": [entry]}, sort_keys=False))
