"""iosg train-tsn / eval-tsn: the Target Similarity Network."""

from __future__ import annotations

from pathlib import Path
from typing import List

import typer
from rich.markup import escape
from rich.table import Table

from iosg_cli.commands.ui import console, err_console, progress_bar


def train_tsn_command(
    data: Path = typer.Option(..., "--data", help="Dataset folder from 'iosg gen-data'."),
    run: Path = typer.Option(..., "--run", help="Run folder (checkpoints/<step>/, last, run.json, training_curve.png); "
                                                "resumed if it holds a checkpoint."),
    steps: int = typer.Option(3000, "--steps", min=1),
    input_mode: str = typer.Option(None, "--input", help="crop-rgbd (default), rgbd or rgb. A resumed run keeps the "
                                                         "settings it was started with unless given (the same)."),
    loss: str = typer.Option(None, "--loss", help="both (default: BCE + triplet), bce or triplet."),
    arch: str = typer.Option(None, "--arch", help="resnet18 (default) or resnet50."),
    width: int = typer.Option(None, "--width", min=4, help="Channels of the first stage (default 16)."),
    lr: float = typer.Option(None, "--lr", help="Adam's learning rate (default 0.0005)."),
    objects_per_episode: int = typer.Option(None, "--objects-per-episode", min=2, help="Default 16."),
    checkpoint_every: int = typer.Option(None, "--checkpoint-every", min=1, help="Default 250."),
    colour_drop: float = typer.Option(None, "--colour-drop", min=0.0, max=1.0,
                                      help="Share of episodes whose crops all lose their colour (greyscale, one "
                                           "hue rotation or one uniform colour), so shape has to decide (default "
                                           "0.3)."),
    colour_neighbours: float = typer.Option(None, "--colour-neighbours", min=0.0, max=1.0,
                                            help="Share of episodes made of one object and the objects nearest "
                                                 "it in mean colour (hard negatives: same colour, other shape; "
                                                 "default 0.6)."),
    leave_out: List[str] = typer.Option([], "--leave-out", help="Object source kept out of training and validation "
                                                                "(a family, e.g. 'ycb' drops ycb and ycb-plain); "
                                                                "repeatable. For leave-one-source-out checks."),
    seed: int = typer.Option(None, "--seed", help="Default 0."),
    threads: int = typer.Option(2, "--threads", min=1, max=256, help="CPU threads for torch."),
    fresh: bool = typer.Option(False, "--fresh", help="Start a new run, never resuming (a --run folder that already holds checkpoints is refused)."),
):
    """Train a TSN on CPU (episodes of objects, BCE + batch-hard triplet, Adam), resuming exactly."""
    from iosg_cli.errors import IosgError
    from iosg_cli.fileio import check_output_dir
    from iosg_cli.train.tsn import check_run, resumed_configs, train_tsn

    check_output_dir(run, "--run")               # a file there, or above it: said before any training
    model_options = {"input_mode": input_mode, "loss": loss, "arch": arch, "width": width}
    train_options = {"steps": steps, "lr": lr, "objects_per_episode": objects_per_episode,
                     "checkpoint_every": checkpoint_every, "seed": seed, "colour_drop": colour_drop,
                     "colour_neighbours": colour_neighbours, "leave_out": tuple(leave_out) or None, "threads": threads}
    try:                                         # options left out: a resumed run's own, else the defaults
        model_cfg, cfg = resumed_configs(run, model_options, train_options, resume=not fresh)
    except ValueError as exc:
        raise IosgError(str(exc), source="train-tsn options", fix="see 'iosg train-tsn --help'") from None
    check_run(run, model_cfg, cfg, resume=not fresh)     # a foreign folder, other settings: said before training
    with progress_bar() as bar:
        task = bar.add_task("training TSN", total=steps)

        def show(step, rec):
            text = f"loss {rec['loss']:.3f}" + (f", val {100 * rec['val']:.1f} %" if "val" in rec else "")
            bar.update(task, completed=step, description=f"training TSN ({text})")

        result = train_tsn(data, run, model_cfg, cfg, progress=show, resume=not fresh)
    vals = [h for h in result["history"] if "val" in h]
    if vals:
        console.print(f"step {result['steps']}: validation {cfg.ways}-way 1-shot accuracy {100 * vals[-1]['val']:.1f} %")
    last = (run / "checkpoints" / "last").read_text().strip()
    console.print(escape(f"checkpoints in {run / 'checkpoints'} (last: {last}); curve in "
                         f"{run / 'training_curve.png'}"), highlight=False, soft_wrap=True)


def _interval(r: dict) -> str:
    return f"{100 * r['ci95_low']:.1f}-{100 * r['ci95_high']:.1f}"


def eval_tsn_command(
    data: Path = typer.Option(..., "--data", help="Dataset folder from 'iosg gen-data'."),
    models: List[str] = typer.Option([], "--model", help="Checkpoint folder(s), run folder(s) or zoo:NAME; repeat "
                                                         "to compare (ablations). Default: zoo:tsn-default."),
    splits: List[str] = typer.Option(["test", "novel"], "--split", help="Splits to evaluate (repeatable); "
                                                                       "SPLIT:FAMILY keeps one family's objects "
                                                                       "(e.g. test:ycb)."),
    ways: int = typer.Option(5, "--ways", min=2),
    episodes: int = typer.Option(1000, "--episodes", min=10),
    worst: int = typer.Option(5, "--worst", min=0, help="Objects listed per split with the lowest accuracy as target."),
    seed: int = typer.Option(0, "--seed"),
    out: Path = typer.Option(Path("tsn_eval.json"), "--out", "-o"),
):
    """N-way 1-shot accuracy of one or more TSNs on dataset splits, with a 95 % interval from a bootstrap over
    target objects, and the objects it fails on most; candidates in random order, ties split; table + JSON."""
    from iosg_cli.data.dataset import load_split_selection
    from iosg_cli.evaluation.inputs import tsn_eval_inputs
    from iosg_cli.fileio import atomic_write_json, check_output_file, refuse_input_as_output
    from iosg_cli.models.checkpoint import default_model
    from iosg_cli.models.tsn import load_tsn
    from iosg_cli.train.nway import CI_METHOD
    from iosg_cli.train.tsn import n_way_accuracy

    names = list(models) or [default_model("tsn")]
    refuse_input_as_output(out, tsn_eval_inputs(data, names), "--out")
    check_output_file(out, "--out")
    rows = []
    loaded = {s: load_split_selection(data, s) for s in splits}
    for name in names:
        label = str(name)
        model = load_tsn(name)
        c = model.config
        for split, objs in loaded.items():
            res = n_way_accuracy(model, objs, ways, episodes, seed, source=f"{label} on split {split!r}")
            res["worst_objects"] = sorted(res["per_object"], key=lambda o: (o["accuracy"], o["object"]))[:worst]
            rows.append({"model": label, "input": c.input_mode, "loss": c.loss, "arch": c.arch,
                         "width": c.width, "split": split, **res})
    table = Table(title=f"{ways}-way 1-shot accuracy ({episodes} episodes per split; 95 % interval: "
                        f"bootstrap over target objects)")
    for col in ("model", "input", "loss", "split", "objects", "accuracy", "95 % interval", "ties"):
        table.add_column(col)
    for r in rows:
        table.add_row(escape(r["model"]), r["input"], r["loss"], escape(r["split"]), str(r["objects"]),
                      f"{100 * r['accuracy']:.1f} %", _interval(r), str(r["ties"]))
    console.print(table)
    if worst:
        hard = Table(title=f"objects with the lowest accuracy as target (at most {worst} per model and split)")
        for col in ("model", "split", "object", "episodes", "accuracy"):
            hard.add_column(col)
        for r in rows:
            for o in r["worst_objects"]:
                hard.add_row(escape(r["model"]), escape(r["split"]), escape(str(o["object"])), str(o["episodes"]),
                             f"{100 * o['accuracy']:.1f} %")
        console.print(hard)
    for r in rows:
        if r["ties"] > r["episodes"] // 2:
            err_console.print(f"[yellow]warning:[/yellow] {escape(r['model'])} on {escape(r['split'])}: the target "
                              f"tied for the top score in {r['ties']} of {r['episodes']} episodes (the model scores "
                              f"candidates alike); ties count 1/k", highlight=False)
    atomic_write_json(out, {"ways": ways, "episodes": episodes, "seed": seed, "ci_method": CI_METHOD,
                            "results": rows})
    console.print(escape(f"wrote {out}"), highlight=False, soft_wrap=True)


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
    from iosg_cli.errors import IosgError
    from iosg_cli.evaluation.inputs import tsn_eval_inputs
    from iosg_cli.fileio import check_output_dir, check_output_file, refuse_input_as_output
    from iosg_cli.train.tsn import TSNTrainConfig, config_from_options, train_tsn

    check_output_dir(out_dir, "--out-dir")
    runs = [out_dir / f"{mode}-{loss}" for mode, loss in ABLATIONS]
    refuse_input_as_output(out, tsn_eval_inputs(data, [out_dir, *runs]), "--out")   # before any training
    check_output_file(out, "--out")
    for run in runs:
        if out.resolve().is_relative_to(run.resolve()):
            raise IosgError(f"the output would be inside the run folder {run}, which training writes",
                            source="--out", fix="choose a path outside the variants' run folders")
    with progress_bar() as bar:
        task = bar.add_task("ablation runs", total=len(ABLATIONS) * steps)
        for k, ((mode, loss), run) in enumerate(zip(ABLATIONS, runs)):
            train_tsn(data, run, config_from_options(input_mode=mode, loss=loss),
                      TSNTrainConfig(steps=steps, seed=seed, checkpoint_every=max(1, steps // 4),
                                     val_every=max(1, steps // 4)),
                      progress=lambda step, rec, k=k: bar.update(task, completed=k * steps + step))
    eval_tsn_command(data=data, models=[str(run) for run in runs], splits=splits, ways=ways, episodes=episodes,
                     seed=seed, out=out)
    import json

    from iosg_cli.fileio import atomic_write_json

    atomic_write_json(out, {**json.loads(out.read_text()), "steps_per_variant": steps})
