"""iosg eval: run a policy on scenes and report success rates."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer
from rich.table import Table

from iosg_cli.commands.ui import console, fmt_num, fmt_rate, progress_bar
from iosg_cli.errors import IosgError


def expand_scenes(scenes: list[str]) -> list[Path]:
    """Paths, folders, globs, or shipped names ('coordination', 'all'); nothing means all shipped test scenes."""
    from iosg_cli.scene.loader import find_scene_files, load_scene
    from iosg_cli.scene.shipped import resolve_shipped

    files: list[Path] = []
    for item in scenes or ["all"]:
        if not Path(item).exists() and not any(c in item for c in "*?["):
            shipped = resolve_shipped(item)
            if shipped:
                files.extend(shipped)
                continue
        files.extend(find_scene_files([item]))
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
    workers: int = typer.Option(1, "--workers", "-w", min=1, help="Parallel worker processes."),
    out: Path = typer.Option(Path("results.json"), "--out", "-o", help="JSON report to write."),
    record: Optional[Path] = typer.Option(None, "--record", help="Folder for per-step PNGs."),
    max_motions: Optional[int] = typer.Option(None, "--max-motions", min=1, help="Override the scenes' motion limits."),
    similarity: Optional[str] = typer.Option(None, "--similarity", help="Give policies the similarity heightmap S "
                                                                         "of this backend (tsn, color-hist, ...)."),
    segmenter: str = typer.Option("depth", "--segmenter", help="Segmenter used with --similarity."),
    model: Optional[str] = typer.Option(None, "--model", help="Checkpoint for --similarity tsn: a folder or zoo:NAME."),
):
    """Run a policy on scenes, N trials each, with the paper's protocol; print a table and write JSON."""
    from iosg_cli.evaluation.runner import EvalConfig, run_evaluation, summarise
    from iosg_cli.fileio import atomic_write_json
    from iosg_cli.policy import POLICIES

    POLICIES.get(policy)
    if model and not similarity:
        similarity = "tsn"                     # a model without a backend means the TSN
    if similarity:
        from iosg_cli.perception import SEGMENTERS, SIMILARITY

        SIMILARITY.get(similarity)
        SEGMENTERS.get(segmenter)
    if model:
        from iosg_cli.models.checkpoint import load_checkpoint
        from iosg_cli.models.tsn import TSN

        load_checkpoint(model, "tsn", TSN)     # resolve (and pull) once, before the workers start
    files = expand_scenes(scenes)
    config = EvalConfig(policy=policy, trials=trials, seed=seed, workers=workers,
                        record_dir=str(record) if record else None, max_motions=max_motions,
                        similarity=similarity, segmenter=segmenter, model=model)
    with progress_bar() as bar:
        task = bar.add_task(f"{policy} on {len(files)} scene(s)", total=len(files) * trials)
        results = run_evaluation(files, config, progress=lambda r: bar.advance(task))
    report = summarise(results, config)
    atomic_write_json(out, report)
    console.print(results_table(report))
    console.print(f"wrote {out}" + (f", step pictures under {record}" if record else ""))


def results_table(report: dict) -> Table:
    table = Table(title=f"policy: {report['policy']}  (seed {report['seed']}, {report['trials_per_case']} trials per case)")
    for col, justify in (("scene", "left"), ("task", "left"), ("trials", "right"), ("invalid", "right"),
                         ("success", "right"), ("mean motions", "right")):
        table.add_column(col, justify=justify)
    for case in report["cases"]:
        table.add_row(case["scene"], case["task"], str(case["trials"]), str(case["invalid_trials"]),
                      fmt_rate(case["success_rate"]), fmt_num(case["mean_motions"]))
    table.add_section()
    for task, stats in report["by_task"].items():
        table.add_row(f"[italic]all {task}", task, str(stats["trials"]), str(stats["invalid_trials"]),
                      fmt_rate(stats["success_rate"]), fmt_num(stats["mean_motions"]))
    o = report["overall"]
    table.add_row("[bold]overall", "", str(o["trials"]), str(o["invalid_trials"]), f"[bold]{fmt_rate(o['success_rate'])}",
                  fmt_num(o["mean_motions"]))
    return table
