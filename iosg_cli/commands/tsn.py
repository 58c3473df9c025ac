"""iosg train-tsn / eval-tsn: the Target Similarity Network."""

from __future__ import annotations

from pathlib import Path
from typing import List

import typer
from rich.table import Table

from iosg_cli.commands.ui import console, progress_bar


def train_tsn_command(
    data: Path = typer.Option(..., "--data", help="Dataset folder from 'iosg gen-data'."),
    run: Path = typer.Option(..., "--run", help="Run folder (checkpoints/<step>/, last); resumed if it exists."),
    steps: int = typer.Option(3000, "--steps", min=1),
    input_mode: str = typer.Option("crop-rgbd", "--input", help="crop-rgbd, rgbd or rgb."),
    loss: str = typer.Option("both", "--loss", help="both (BCE + triplet), bce or triplet."),
    arch: str = typer.Option("resnet18", "--arch", help="resnet18 or resnet50."),
    width: int = typer.Option(16, "--width", min=4, help="Channels of the first stage."),
    lr: float = typer.Option(5e-4, "--lr"),
    objects_per_episode: int = typer.Option(16, "--objects-per-episode", min=2),
    checkpoint_every: int = typer.Option(250, "--checkpoint-every", min=1),
    seed: int = typer.Option(0, "--seed"),
    fresh: bool = typer.Option(False, "--fresh", help="Ignore existing checkpoints in --run."),
):
    """Train a TSN on CPU (episodes of objects, BCE + batch-hard triplet, Adam), resuming exactly."""
    from iosg_cli.errors import IosgError
    from iosg_cli.train.tsn import TSNTrainConfig, config_from_options, train_tsn

    try:
        model_cfg = config_from_options(input_mode=input_mode, loss=loss, arch=arch, width=width)
    except ValueError as exc:
        raise IosgError(str(exc), source="train-tsn options", fix="see 'iosg train-tsn --help'") from None
    cfg = TSNTrainConfig(steps=steps, lr=lr, objects_per_episode=objects_per_episode,
                         checkpoint_every=checkpoint_every, val_every=checkpoint_every, seed=seed)
    with progress_bar() as bar:
        task = bar.add_task("training TSN", total=steps)

        def show(step, rec):
            text = f"loss {rec['loss']:.3f}" + (f", val {100 * rec['val']:.1f} %" if "val" in rec else "")
            bar.update(task, completed=step, description=f"training TSN ({text})")

        result = train_tsn(data, run, model_cfg, cfg, progress=show, resume=not fresh)
    vals = [h for h in result["history"] if "val" in h]
    if vals:
        console.print(f"step {result['steps']}: validation {cfg.ways}-way 1-shot accuracy {100 * vals[-1]['val']:.1f} %")
    console.print(f"checkpoints in {run}/checkpoints (last: {(run / 'checkpoints' / 'last').read_text().strip()})")
    from iosg_cli.train.plots import training_curve

    training_curve(result["history"], run / "training_curve.png")


def eval_tsn_command(
    data: Path = typer.Option(..., "--data", help="Dataset folder from 'iosg gen-data'."),
    models: List[str] = typer.Option([], "--model", help="Checkpoint folder(s), run folder(s) or zoo:NAME; repeat "
                                                         "to compare (ablations). Default: zoo:tsn-default."),
    splits: List[str] = typer.Option(["test", "novel"], "--split", help="Splits to evaluate (repeatable)."),
    ways: int = typer.Option(5, "--ways", min=2),
    episodes: int = typer.Option(1000, "--episodes", min=10),
    seed: int = typer.Option(0, "--seed"),
    out: Path = typer.Option(Path("tsn_eval.json"), "--out", "-o"),
):
    """N-way 1-shot accuracy of one or more TSNs on dataset splits; table + JSON."""
    from iosg_cli.data.dataset import load_split
    from iosg_cli.fileio import atomic_write_json
    from iosg_cli.models.tsn import load_tsn
    from iosg_cli.train.tsn import n_way_accuracy

    rows = []
    loaded = {s: load_split(data, s) for s in splits}
    for name in models or [None]:
        model = load_tsn(name)
        c = model.config
        for split, objs in loaded.items():
            res = n_way_accuracy(model, objs, ways, episodes, seed)
            rows.append({"model": str(name or "default"), "input": c.input_mode, "loss": c.loss, "arch": c.arch,
                         "width": c.width, "split": split, **res})
    table = Table(title=f"{ways}-way 1-shot accuracy ({episodes} episodes per split)")
    for col in ("model", "input", "loss", "split", "objects", "accuracy"):
        table.add_column(col)
    for r in rows:
        table.add_row(r["model"], r["input"], r["loss"], r["split"], str(r["objects"]),
                      f"{100 * r['accuracy']:.1f} % ± {100 * r['ci95']:.1f}")
    console.print(table)
    atomic_write_json(out, {"ways": ways, "episodes": episodes, "seed": seed, "results": rows})
    console.print(f"wrote {out}")


ABLATIONS = (("crop-rgbd", "both"), ("rgbd", "both"), ("rgb", "both"), ("crop-rgbd", "bce"), ("crop-rgbd", "triplet"))


def tsn_ablation_command(
    data: Path = typer.Option(..., "--data", help="Dataset folder from 'iosg gen-data'."),
    out_dir: Path = typer.Option(..., "--out-dir", help="One run folder per variant is made (or resumed) here."),
    steps: int = typer.Option(3000, "--steps", min=1, help="Training steps per variant."),
    splits: List[str] = typer.Option(["test", "novel"], "--split"),
    ways: int = typer.Option(5, "--ways", min=2),
    episodes: int = typer.Option(1000, "--episodes", min=10),
    seed: int = typer.Option(0, "--seed"),
    out: Path = typer.Option(Path("tsn_ablation.json"), "--out", "-o"),
):
    """The paper's Table II in one command: train every input / loss variant (resumably), then evaluate them all."""
    from iosg_cli.train.tsn import TSNTrainConfig, config_from_options, train_tsn

    runs = []
    with progress_bar() as bar:
        task = bar.add_task("ablation runs", total=len(ABLATIONS) * steps)
        for k, (mode, loss) in enumerate(ABLATIONS):
            run = out_dir / f"{mode}-{loss}"
            train_tsn(data, run, config_from_options(input_mode=mode, loss=loss),
                      TSNTrainConfig(steps=steps, seed=seed, checkpoint_every=max(1, steps // 4),
                                     val_every=max(1, steps // 4)),
                      progress=lambda step, rec, k=k: bar.update(task, completed=k * steps + step))
            runs.append(str(run))
    eval_tsn_command(data=data, models=runs, splits=splits, ways=ways, episodes=episodes, seed=seed, out=out)
    import json

    from iosg_cli.fileio import atomic_write_json

    atomic_write_json(out, {**json.loads(out.read_text()), "steps_per_variant": steps})
