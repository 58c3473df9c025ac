"""iosg eval-qmaps: how well a DQN bundle's Q-maps rank grasps and pushes by what the simulator says they do."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer
from rich.markup import escape
from rich.table import Table

from iosg_cli.commands.ui import console, err_console, fmt_num, fmt_rate, progress_bar
from iosg_cli.errors import IosgError


def eval_qmaps_command(
    scenes: List[str] = typer.Argument(None, help="Scene files, folders, globs, or shipped groups "
                                                   "(coordination, exploration, confusing, all). Default: all."),
    model: Optional[str] = typer.Option(None, "--model", help="The bundle (dqn/ beside coordinator/): a train-dqn "
                                                           "run folder, a checkpoint folder or zoo:NAME. Default: "
                                                           "zoo:coordination-default."),
    tries: int = typer.Option(8, "--tries", help="The model's best distinct grasps tried per state."),
    pushes: int = typer.Option(2, "--pushes", help="The model's best distinct pushes tried per state."),
    oracle_tries: int = typer.Option(4, "--oracle-tries", help="The heuristic oracle's grasp candidates tried "
                                                               "per state (0: none)."),
    min_distance: int = typer.Option(6, "--min-distance", help="Distinct tries lie this many heightmap pixels "
                                                               "apart at least."),
    trials: int = typer.Option(1, "--trials", "-n", help="States per scene: trial k is the initial scene of "
                                                         "'iosg eval' trial k with the same --seed."),
    seed: int = typer.Option(0, "--seed", help="Run seed, as iosg eval's."),
    out: Path = typer.Option(Path("qmaps.json"), "--out", "-o", help="JSON report to write."),
    pictures: Optional[Path] = typer.Option(None, "--pictures", help="New (or empty) folder for one PNG per state "
                                            "(SCENE/trial_NNN.png): Q_g and Q_p over the colour heightmap with the "
                                            "tries marked; put in place whole when the run ends."),
    similarity: str = typer.Option("tsn", "--similarity", help="Similarity backend giving the DQN its S "
                                                              "(tsn as eval's learned policies; oracle, ...)."),
    segmenter: str = typer.Option("depth", "--segmenter", help="Segmenter used with --similarity."),
    similarity_model: Optional[str] = typer.Option(None, "--similarity-model",
                                                   help="Checkpoint for --similarity tsn: a folder or zoo:NAME."),
    variant: str = typer.Option("iosg", "--variant", help="Coordinator giving p_c in the report: iosg (f_a) or "
                                                          "gti."),
    workers: int = typer.Option(1, "--workers", "-w", help="Parallel local worker processes over the states."),
    device: str = typer.Option("cpu", "--device", help="cpu, or cuda when torch sees a GPU."),
):
    """Try the model's best grasps (and pushes) and the oracle's in the simulator; report how Q ranks them."""
    from iosg_cli.commands.eval import expand_scenes
    from iosg_cli.evaluation.inputs import model_inputs, similarity_model_inputs
    from iosg_cli.evaluation.qmaps import QmapEvalConfig, evaluate_qmaps
    from iosg_cli.evaluation.report import write_report
    from iosg_cli.fileio import check_output_file, refuse_input_as_output
    from iosg_cli.models.bundle import BUNDLE_FOLDERS, VARIANTS
    from iosg_cli.models.device import check_device
    from iosg_cli.policy.coordinator import DEFAULT_BUNDLE, resolve_bundle

    if variant not in VARIANTS:
        raise IosgError(f"unknown coordinator variant {variant!r}", source="--variant",
                        fix=f"use one of: {', '.join(VARIANTS)}")
    config = QmapEvalConfig(trials=trials, seed=seed, tries=tries, pushes=pushes, oracle_tries=oracle_tries,
                            min_distance_px=min_distance, similarity=similarity or None, segmenter=segmenter,
                            similarity_model=similarity_model, coordinator=BUNDLE_FOLDERS[variant],
                            device=check_device(device), workers=workers).validate()
    files = expand_scenes(scenes)
    inputs = [*files, *model_inputs(model or DEFAULT_BUNDLE), *similarity_model_inputs(similarity, similarity_model)]
    refuse_input_as_output(out, inputs, "--out")
    check_output_file(out, "--out")
    if pictures is not None:
        _check_pictures(pictures, out, inputs)
    if similarity_model:
        from iosg_cli.models.checkpoint import load_checkpoint
        from iosg_cli.models.tsn import TSN

        load_checkpoint(similarity_model, "tsn", TSN)        # resolve (and pull) once, before the states start
    folder = resolve_bundle(model)
    made: list[Path] = []
    tmp = None
    if pictures is not None:
        from dataclasses import replace

        from iosg_cli.fileio import missing_folders, new_folder_beside

        made = missing_folders(pictures)
        tmp = new_folder_beside(pictures, "pictures")
        config = replace(config, pictures_dir=str(tmp))
    from iosg_cli.evaluation.runner import EvaluationInterrupted, signals_raise

    try:
        with signals_raise(), progress_bar() as bar:      # SIGTERM, like Ctrl-C, stops the workers first
            task = bar.add_task(f"Q-maps on {len(files)} scene(s)", total=len(files) * trials)
            report = evaluate_qmaps(str(folder), files, config, progress=lambda s: bar.advance(task))
    except BaseException as exc:
        if tmp is not None:
            from iosg_cli.fileio import discard_folder

            discard_folder(tmp, made)
        if isinstance(exc, (KeyboardInterrupt, EvaluationInterrupted)):
            import signal

            name = "SIGINT" if isinstance(exc, KeyboardInterrupt) else signal.Signals(exc.signum).name
            err_console.print(f"[red]interrupted[/] by {name}: no report was written"
                              + (" (nor pictures)" if tmp else ""), highlight=False)
            raise typer.Exit(130 if isinstance(exc, KeyboardInterrupt) else 128 + exc.signum) from None
        raise
    report["model"] = model or DEFAULT_BUNDLE
    report["settings"]["pictures"] = str(pictures) if pictures else None
    report["settings"].pop("pictures_dir", None)
    console.print(qmaps_table(report))
    try:
        write_report(report, out)
    finally:
        if tmp is not None:
            _place_pictures(tmp, pictures)
    console.print(escape(f"wrote {out}" + (f", pictures under {pictures}" if pictures else "")), highlight=False,
                  soft_wrap=True)


def _check_pictures(pictures: Path, out: Path, inputs: list) -> None:
    """--pictures: a new or empty folder, no input, not holding --out."""
    from iosg_cli.fileio import check_replaceable_folder, is_within, refuse_input_as_output

    refuse_input_as_output(pictures, inputs, "--pictures")
    if is_within(out.expanduser().resolve(), pictures.expanduser().resolve()):
        raise IosgError("--out lies inside the --pictures folder", source="--out",
                        fix="write the JSON report outside the pictures folder")
    check_replaceable_folder(pictures, False, lambda p: False, "pictures folder", "eval-qmaps pictures folder",
                             "give a new or empty folder for --pictures", option="--pictures")


def _place_pictures(tmp: Path, pictures: Path) -> None:
    from iosg_cli.fileio import move_folder_into_place

    try:
        move_folder_into_place(tmp, pictures, False)
    except OSError as exc:
        raise IosgError(f"the pictures could not be put at {pictures} ({exc.strerror or exc}); they are kept in "
                        f"{tmp}", source="--pictures", fix=f"move {tmp} where you want the pictures") from None


def qmaps_table(report: dict) -> Table:
    """Per scene and overall: states, tries, AUCs and top-1 rates."""
    s = report["settings"]
    table = Table(title=f"Q-maps of {escape(str(report['model']))}  (seed {s['seed']}, {s['trials']} state(s) per "
                        f"scene, {s['tries']} model + {s['oracle_tries']} oracle grasps, {s['pushes']} pushes)",
                  caption="grasp AUC: Q_g ranking 'held the target' over all grasp tries; top-1: the grasp the model "
                          "executes held it (graspable: in states where some try held it; on target: it lies on the "
                          "visible target); top-N: one of the model's tries held it; push AUC: Q_p ranking reward > 0")
    table.add_column("scene", no_wrap=True)
    for col in ("states", "grasps", "held", "grasp AUC", "top-1", "top-1 graspable", "top-1 on target", "top-N",
                "pushes", "push AUC"):
        table.add_column(col, justify="right")

    def row(label: str, m: dict) -> None:
        states = str(m["states"]) + (f" (+{m['invalid_states']} invalid)" if m["invalid_states"] else "")
        table.add_row(label, states, str(m["grasp_tries"]), str(m["held"]), fmt_num(m["grasp_auc"], 3),
                      fmt_rate(m["top1_success"]), fmt_rate(m["top1_success_graspable"]), fmt_rate(m["top1_on_target"]),
                      fmt_rate(m["topn_success"]), str(m["push_tries"]), fmt_num(m["push_auc"], 3))

    for name, m in report["scenes"].items():
        row(escape(name), m)
    table.add_section()
    row("[bold]overall", report["overall"])
    return table
