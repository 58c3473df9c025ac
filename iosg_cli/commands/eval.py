"""iosg eval: run a policy on scenes and report success rates."""

from __future__ import annotations

import signal
from pathlib import Path
from typing import List, Optional

import typer
from rich.markup import escape
from rich.table import Table

from iosg_cli.commands.ui import console, err_console, fmt_num, fmt_rate, progress_bar
from iosg_cli.errors import IosgError


def expand_scenes(scenes: list[str]) -> list[Path]:
    """Paths, folders, globs, or shipped names ('coordination', 'all'); nothing means all shipped test scenes."""
    from iosg_cli.scene.loader import load_scene
    from iosg_cli.scene.shipped import scene_files

    files = scene_files(scenes or ["all"])
    if not files:
        raise IosgError("no scenes to run", fix="give scene files, folders, globs or a shipped group such as 'coordination'")
    for f in files:
        load_scene(f)   # validate everything before the first trial starts
    return files


def eval_command(
    scenes: List[str] = typer.Argument(None, help="Scene files, folders, globs, or shipped groups "
                                                   "(coordination, exploration, confusing, all). Default: all."),
    policy: str = typer.Option("heuristic", "--policy", "-p", help="Policy name (random, heuristic, ...)."),
    trials: int = typer.Option(5, "--trials", "-n", min=1, help="Trials per scene."),
    seed: int = typer.Option(0, "--seed", help="Run seed: the same seed gives the same results."),
    workers: int = typer.Option(1, "--workers", "-w", min=1, help="Parallel workers (processes, or Ray tasks)."),
    backend: str = typer.Option("local", "--backend", help="local (processes on this machine) or ray "
                                                           "(pip install 'iosg[ray]'); same results for a seed."),
    ray_address: Optional[str] = typer.Option(None, "--ray-address", help="Ray cluster to join ('auto': the one "
                                                                          "'ray start' runs here; HOST:PORT). "
                                                                          "Default: start a local Ray instance."),
    out: Path = typer.Option(Path("results.json"), "--out", "-o", help="JSON report to write."),
    record: Optional[Path] = typer.Option(None, "--record", help="New (or empty) folder for per-step PNGs "
                                          "(SCENE/trial_NNN/step_NN.png), put in place whole when the run ends. A "
                                          "non-empty folder is refused; with --force an earlier eval record there is "
                                          "replaced as a whole (nothing else is deleted)."),
    max_motions: Optional[int] = typer.Option(None, "--max-motions", min=1, help="Override the scenes' motion limits."),
    similarity: Optional[str] = typer.Option(None, "--similarity", help="Give policies the similarity heightmap S "
                                                                         "of this backend (tsn, color-hist, ...)."),
    segmenter: str = typer.Option("depth", "--segmenter", help="Segmenter used with --similarity."),
    model: Optional[str] = typer.Option(None, "--model", help="The learned policy's models (iosg-coordinator, "
                                                           "gti-coordinator): a train-dqn run folder, a checkpoint "
                                                           "folder or zoo:NAME. Default: zoo:coordination-default."),
    similarity_model: Optional[str] = typer.Option(None, "--similarity-model",
                                                   help="Checkpoint for --similarity tsn: a folder or zoo:NAME."),
    tau: Optional[float] = typer.Option(None, "--tau", help="Grasp threshold of a coordinator policy, in [0, 1] "
                                                            "(default: the one its checkpoint was given by ROC)."),
    device: str = typer.Option("cpu", "--device", help="cpu, or cuda for learned policies when torch sees a GPU."),
    avoid_failed: bool = typer.Option(True, "--avoid-failed/--repeat-failed",
                                      help="Coordinator policies: skip a push or grasp that just failed on an "
                                           "unchanged scene (VPG's change detection, GTI's failure map)."),
    force: bool = typer.Option(False, "--force", help="Replace an earlier eval record at --record (a folder holding "
                                                      "only iosg-record.json and the step pictures)."),
):
    """Run a policy on scenes, N trials each, with the paper's protocol; print a table and write JSON."""
    from iosg_cli.evaluation.inputs import similarity_model_inputs
    from iosg_cli.evaluation.record import check_record_folder
    from iosg_cli.evaluation.report import write_report
    from iosg_cli.evaluation.runner import EvalConfig, EvaluationInterrupted, run_evaluation, summarise
    from iosg_cli.fileio import check_output_file, refuse_input_as_output
    from iosg_cli.parallel.executor import ExecutorConfig
    from iosg_cli.policy import POLICIES
    from iosg_cli.policy.coordinator import check_tau

    check_tau(tau, "--tau")
    ExecutorConfig(backend, workers, ray_address).validate()     # before anything is read or made

    factory = POLICIES.get(policy)
    learned = getattr(factory, "learned", False)
    if model and not learned:
        raise IosgError(f"policy {policy!r} takes no --model", source="--model",
                        fix="use --model with iosg-coordinator or gti-coordinator; a TSN for --similarity goes to "
                            "--similarity-model")
    if learned and not similarity:
        similarity = getattr(factory, "default_similarity", "tsn")      # learned policies read S
    if similarity_model and not similarity:
        similarity = "tsn"                     # a model without a backend means the TSN
    if similarity:
        from iosg_cli.perception import SEGMENTERS, SIMILARITY

        SIMILARITY.get(similarity)
        SEGMENTERS.get(segmenter)
    files = expand_scenes(scenes)
    # every check before the first trial (and before a model is downloaded)
    inputs = [*files, *similarity_model_inputs(similarity, similarity_model)]
    if learned:
        from iosg_cli.evaluation.inputs import model_inputs
        from iosg_cli.policy.coordinator import DEFAULT_BUNDLE

        inputs += model_inputs(model or DEFAULT_BUNDLE)
    refuse_input_as_output(out, inputs, "--out")
    check_output_file(out, "--out")
    if force and record is None:
        raise IosgError("--force replaces an earlier --record folder, and no --record is given", source="--force",
                        fix="add --record DIR, or leave --force out")
    replace_record = check_record_folder(record, force, out) if record is not None else False
    if similarity_model:
        from iosg_cli.models.checkpoint import load_checkpoint
        from iosg_cli.models.tsn import TSN

        load_checkpoint(similarity_model, "tsn", TSN)     # resolve (and pull) once, before the workers start
    options: tuple = ()
    if learned:
        from iosg_cli.models.device import check_device
        from iosg_cli.policy.coordinator import resolve_bundle

        check_device(device)

        folder = resolve_bundle(model)                   # resolve (and pull) once, before the workers start
        factory(model=str(folder), tau=tau)              # and check that the models load
        options = (("model", str(folder)), ("tau", tau), ("device", device), ("avoid_failed", avoid_failed))
    elif tau is not None:
        raise IosgError(f"policy {policy!r} has no grasp threshold", source="--tau",
                        fix="use --tau with iosg-coordinator or gti-coordinator")
    elif not avoid_failed:
        raise IosgError(f"policy {policy!r} keeps no memory of failed motions", source="--repeat-failed",
                        fix="use --repeat-failed with iosg-coordinator or gti-coordinator")
    pictures, made = _start_record(record)
    config = EvalConfig(policy=policy, trials=trials, seed=seed, workers=workers, backend=backend,
                        ray_address=ray_address,
                        record_dir=str(pictures) if pictures else None, max_motions=max_motions,
                        similarity=similarity, segmenter=segmenter, model=similarity_model, policy_options=options)
    try:
        with progress_bar() as bar:
            task = bar.add_task(f"{escape(policy)} on {len(files)} scene(s)", total=len(files) * trials)
            results = run_evaluation(files, config, progress=lambda r: bar.advance(task))
    except (KeyboardInterrupt, EvaluationInterrupted) as exc:
        _drop_record(pictures, made)
        name = "SIGINT" if isinstance(exc, KeyboardInterrupt) else signal.Signals(exc.signum).name
        err_console.print(f"[red]interrupted[/] by {name}: the workers were stopped and no report was written"
                          + (" (nor step pictures)" if pictures else ""), highlight=False)
        raise typer.Exit(130 if isinstance(exc, KeyboardInterrupt) else 128 + exc.signum)
    except BaseException:
        _drop_record(pictures, made)
        raise
    report = summarise(results, config)
    console.print(results_table(report))
    for line in invalid_lines(report):
        console.print(line, highlight=False, soft_wrap=True)
    try:
        write_report(report, out)                      # on failure: a clear error, the results kept elsewhere
    finally:
        if pictures:
            _place_record(pictures, record, replace_record, report)
    console.print(escape(f"wrote {out}" + (f", step pictures under {record}" if record else "")), highlight=False,
                  soft_wrap=True)


def _start_record(record: Path | None) -> tuple[Path | None, list[Path]]:
    """(a new folder beside ``record`` for the pictures, the folders made for it); (None, []) without --record."""
    from iosg_cli.fileio import missing_folders, new_folder_beside, remove_empty_folders

    if record is None:
        return None, []
    made = missing_folders(record)
    try:
        return new_folder_beside(record, "record"), made
    except OSError as exc:
        remove_empty_folders(made)
        raise IosgError(f"cannot create {record} ({exc.strerror or exc})", source="--record",
                        fix="choose a writable location for the step pictures") from None


def _drop_record(pictures: Path | None, made: list[Path]) -> None:
    """Remove an unfinished run's pictures (and the folders made for them)."""
    from iosg_cli.fileio import discard_folder

    if pictures is not None:
        discard_folder(pictures, made)


def _place_record(pictures: Path, record: Path, replace: bool, report: dict) -> None:
    """Mark the finished pictures as an eval record and rename them to ``record`` (replacing an earlier one)."""
    from iosg_cli.evaluation.record import write_record_marker
    from iosg_cli.fileio import move_folder_into_place

    try:
        write_record_marker(pictures, report)
        move_folder_into_place(pictures, record, replace)
    except OSError as exc:
        raise IosgError(f"the step pictures could not be put at {record} ({exc.strerror or exc}); they are kept in "
                        f"{pictures}", source="--record", fix=f"move {pictures} where you want the pictures") from None


def invalid_lines(report: dict) -> list[str]:
    """One line per case with invalid trials: how many, and why (identical reasons grouped)."""
    lines = []
    for case in report["cases"]:
        if not case["invalid_trials"]:
            continue
        reasons: dict[str, list[int]] = {}
        for item in case.get("invalid", []):
            reasons.setdefault(item["reason"], []).append(item["trial"])
        why = "; ".join(f"trial{'s' if len(ts) > 1 else ''} {', '.join(map(str, ts))}: {reason}"
                        for reason, ts in reasons.items())
        lines.append(f"[yellow]{escape(case['scene'])}: {case['invalid_trials']} of {case['trials']} trials "
                     f"invalid[/] (not counted) - {escape(why)}")
    return lines


def results_table(report: dict) -> Table:
    """Per case, per task and overall; a privileged policy's simulated tries per decision when it reports them."""
    table = Table(title=f"policy: {escape(report['policy'])}  (seed {report['seed']}, {report['trials_per_case']} trials per case)")
    tries = "lookahead_tries_per_decision" in report["overall"]
    columns = [("scene", "left"), ("task", "left"), ("trials", "right"), ("invalid", "right"),
               ("success", "right"), ("mean motions", "right")] + ([("sim tries / decision", "right")] if tries else [])
    for col, justify in columns:
        table.add_column(col, justify=justify)

    def row(label: str, task: str, stats: dict, bold: bool = False) -> None:
        rate = fmt_rate(stats["success_rate"])
        cells = [label, task, str(stats["trials"]), str(stats["invalid_trials"]), f"[bold]{rate}" if bold else rate,
                 fmt_num(stats["mean_motions"])]
        if tries:
            cells.append(fmt_num(stats.get("lookahead_tries_per_decision")))
        table.add_row(*cells)

    for case in report["cases"]:
        row(escape(case["scene"]), escape(case["task"]), case)
    table.add_section()
    for task, stats in report["by_task"].items():
        row(f"[italic]all {escape(task)}", escape(task), stats)
    row("[bold]overall", "", report["overall"], bold=True)
    return table
