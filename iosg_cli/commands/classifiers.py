"""iosg train-classifiers / eval-roc: the push-grasp coordinator classifiers and their threshold tau."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer
from rich.markup import escape
from rich.table import Table

from iosg_cli.commands.ui import console, progress_bar


def train_classifiers_command(
    kind: str = typer.Option("coordinator", "--kind", help="Which classifiers: coordinator (f_a and GTI's MLP)."),
    data: Path = typer.Option(..., "--data", help="Training run folder (RUN with coordinator/part-*.npz)."),
    out: Path = typer.Option(..., "--out", help="New folder for OUT/coordinator/ (f_a), OUT/gti-coordinator/, "
                                                "metrics.json and ROC pictures."),
    epochs: int = typer.Option(40, "--epochs", min=1),
    batch_size: int = typer.Option(64, "--batch-size", min=2),
    lr: float = typer.Option(1e-3, "--lr"),
    val_fraction: float = typer.Option(0.2, "--val-fraction", help="Share of the grasps held out (stratified)."),
    min_grasps: int = typer.Option(1000, "--min-grasps", min=2, help="Fewest recorded grasps to choose tau from."),
    up_to_iteration: Optional[int] = typer.Option(None, "--up-to-iteration", help="Use samples up to this iteration."),
    seed: int = typer.Option(0, "--seed"),
    threads: int = typer.Option(2, "--threads", min=1, help="CPU threads for training."),
    force: bool = typer.Option(False, "--force", help="Replace a previous train-classifiers output at --out."),
):
    """Train f_a and the five-feature GTI coordinator on recorded grasps; tau by ROC (Youden) on the held-out part."""
    from dataclasses import asdict

    from iosg_cli.errors import IosgError
    from iosg_cli.evaluation.roc import require_grasps
    from iosg_cli.train.classifier_outputs import check_output_folder, write_outputs
    from iosg_cli.train.coordinator_data import data_folder, load_samples

    if kind != "coordinator":
        raise IosgError(f"unknown classifier kind {kind!r}", source="--kind", fix="use --kind coordinator")
    folder = data_folder(data)
    replace = check_output_folder(out, [data, folder], force)
    samples = load_samples(data, up_to_iteration)
    require_grasps(len(samples["labels"]), min_grasps, source=str(folder))
    from iosg_cli.train.classifiers import ClassifierTrainConfig, fit_both    # torch: only once the inputs are good

    try:
        cfg = ClassifierTrainConfig(epochs=epochs, batch_size=batch_size, lr=lr, val_fraction=val_fraction,
                                    seed=seed, threads=threads).validate()
    except ValueError as exc:
        raise IosgError(str(exc), source="train-classifiers options", fix="see 'iosg train-classifiers --help'") from None
    with progress_bar() as bar:
        task = bar.add_task("training coordinators", total=2 * epochs)
        done = {"iosg": 0, "gti": 0}

        def show(variant, epoch, rec):
            done[variant] = epoch
            bar.update(task, completed=sum(done.values()),
                       description=f"training {variant} (loss {rec['loss']:.3f}, val AUC {rec['val_auc']:.3f})")

        results = fit_both(samples, cfg, progress=show)
    meta = {"kind": kind, "data": str(folder), "up_to_iteration": up_to_iteration, "grasps": len(samples["labels"]),
            "successes": int(samples["labels"].sum()), "min_grasps": min_grasps, "train_config": asdict(cfg)}
    report = write_outputs(out, results, meta, replace)
    table = Table(title=f"coordinators on {len(samples['labels'])} recorded grasps "
                        f"({report['results']['iosg']['val_samples']} held out)")
    for col in ("variant", "train", "validation", "val AUC", "tau", "J", "val accuracy at tau", "seconds"):
        table.add_column(col)
    for variant, m in report["results"].items():
        table.add_row(escape(variant), str(m["train_samples"]), str(m["val_samples"]), f"{m['val_auc']:.3f}",
                      f"{m['tau']:.3f}", f"{m['youden_j']:.3f}", f"{100 * m['val_accuracy_at_tau']:.1f} %",
                      f"{m['seconds']:.1f}")
    console.print(table)
    console.print(escape(f"wrote {out / 'coordinator'}, {out / 'gti-coordinator'} and {out / 'metrics.json'}"),
                  highlight=False, soft_wrap=True)


def eval_roc_command(
    data: Optional[Path] = typer.Option(None, "--data", help="Training run folder whose recorded grasps are scored."),
    scores: Optional[Path] = typer.Option(None, "--scores", help=".npz or JSON with 'scores' and 'labels' instead."),
    model: Optional[str] = typer.Option(None, "--model", help="Coordinator checkpoint, run folder or zoo:NAME "
                                                              "(with --data); of a bundle (a train-dqn run or "
                                                              "checkpoint, zoo:coordination-default) the --variant "
                                                              "coordinator."),
    variant: Optional[str] = typer.Option(None, "--variant", help="Which coordinator: iosg (f_a, a bundle's "
                                                                  "coordinator/; the default) or gti "
                                                                  "(gti-coordinator/)."),
    out: Path = typer.Option(..., "--out", help="PNG: ROC curve beside the score / label scatter."),
    json_out: Optional[Path] = typer.Option(None, "--json", help="Also write the numbers as JSON."),
    min_grasps: int = typer.Option(1000, "--min-grasps", min=2, help="Fewest grasps to choose tau from."),
    up_to_iteration: Optional[int] = typer.Option(None, "--up-to-iteration", help="Use samples up to this iteration."),
):
    """ROC analysis of a coordinator on recorded grasps: AUC and Youden's tau (grasp iff p_c >= tau), one PNG."""
    from iosg_cli.errors import IosgError
    from iosg_cli.evaluation.inputs import model_inputs
    from iosg_cli.evaluation.roc import roc_analysis, roc_figure
    from iosg_cli.fileio import atomic_write_json, check_output_file, refuse_input_as_output
    from iosg_cli.models.bundle import VARIANTS

    if (data is None) == (scores is None):
        raise IosgError("give exactly one of --data and --scores", source="eval-roc options",
                        fix="--data RUN --model CKPT scores recorded grasps; --scores FILE reads given scores")
    if scores is not None and model is not None:
        raise IosgError("--model is used with --data only", source="--model", fix="drop --model, or use --data")
    if data is not None and model is None:
        raise IosgError("--data needs the coordinator to score with", source="--model",
                        fix="add --model CKPT (a coordinator checkpoint such as OUT/coordinator from "
                            "train-classifiers, a train-dqn run folder or zoo:coordination-default)")
    if variant is not None and variant not in VARIANTS:
        raise IosgError(f"unknown coordinator variant {variant!r}", source="--variant",
                        fix=f"use one of: {', '.join(VARIANTS)}")
    if variant is not None and model is None:
        raise IosgError("--variant picks the coordinator of --model", source="--variant",
                        fix="add --data RUN --model CKPT, or drop --variant")
    inputs = [data, scores] + (model_inputs(model) if model else [])
    for path, option in ((out, "--out"), (json_out, "--json")):
        if path is not None:
            refuse_input_as_output(path, inputs, option)
            check_output_file(path, option)
    if json_out is not None and json_out.expanduser().resolve() == out.expanduser().resolve():
        raise IosgError("--json and --out name the same file", source="--json", fix="give two different paths")
    result = roc_analysis(data=data, scores=scores, model=model, up_to_iteration=up_to_iteration,
                          min_grasps=min_grasps, variant=variant)
    summary, model_tau, variant = result["summary"], result["model_tau"], result["variant"]
    roc_figure(result["values"], result["labels"], out, tau=model_tau, title=variant or "", source=result["source"])
    table = Table(title=f"ROC of grasp confidence on {summary['grasps']} grasps (grasp iff p_c >= tau)")
    for col in ("grasps", "successes", "AUC", "tau (Youden)", "J", "accuracy at tau", "model tau", "accuracy at it"):
        table.add_column(col)
    table.add_row(str(summary["grasps"]), str(summary["successes"]), f"{summary['auc']:.3f}", f"{summary['tau']:.3f}",
                  f"{summary['youden_j']:.3f}", f"{100 * summary['accuracy_at_tau']:.1f} %",
                  "-" if model_tau is None else f"{model_tau:.3f}",
                  "-" if model_tau is None else f"{100 * summary['accuracy_at_model_tau']:.1f} %")
    console.print(table)
    if json_out is not None:
        atomic_write_json(json_out, {"data": str(data) if data else None, "scores": str(scores) if scores else None,
                                     "model": model, "variant": variant, "up_to_iteration": up_to_iteration,
                                     **summary})
        console.print(escape(f"wrote {out} and {json_out}"), highlight=False, soft_wrap=True)
    else:
        console.print(escape(f"wrote {out}"), highlight=False, soft_wrap=True)
