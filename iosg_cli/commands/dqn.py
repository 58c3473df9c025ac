"""iosg train-dqn: self-supervised push-grasp learning, the paper's stages 1-3."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.markup import escape
from rich.table import Table

from iosg_cli.commands.ui import console, fmt_num, fmt_rate, progress_bar


def train_dqn_command(
    run: Path = typer.Option(..., "--run", help="Run folder (checkpoints/<iteration>/, last, log.csv); resumed if "
                                                "it holds a checkpoint."),
    config: Path = typer.Option(None, "--config", help="Training config YAML (default: the shipped dqn_default.yaml)."),
    seed: int = typer.Option(None, "--seed", help="Seed of a new run (default 0); a resumed run keeps its own."),
    device: str = typer.Option("cpu", "--device", help="cpu, or cuda when torch sees a GPU."),
    iterations: int = typer.Option(None, "--iterations", min=1,
                                   help="Stop after about this many more iterations (at an episode end); resume later."),
    similarity: str = typer.Option(None, "--similarity", help="Override the config's similarity backend "
                                                              "(e.g. oracle for the ablation or for debugging)."),
    warm_start: str = typer.Option(None, "--warm-start", help="oracle: begin with the heuristic oracle's "
                                                              "demonstrations (a documented option, reported apart "
                                                              "from runs from scratch)."),
    warm_start_iterations: int = typer.Option(300, "--warm-start-iterations", min=1),
    actors: int = typer.Option(0, "--actors", min=0, help="Ape-X-style experience collection: this many actors "
                                                          "play episodes with the learner's weights (each its own "
                                                          "epsilon), the learner trains on what they send. 0: the "
                                                          "serial loop. A run resumes with the same --actors."),
    actor_alpha: float = typer.Option(1.0, "--actor-alpha", min=0.0, help="Actor a explores with epsilon ** (1 + "
                                                                          "alpha * a / (N - 1))."),
    backend: str = typer.Option("local", "--backend", help="Where the actors run: local processes or ray."),
    ray_address: str = typer.Option(None, "--ray-address", help="Ray cluster to join ('auto', HOST:PORT); default: "
                                                                "start a local Ray instance."),
    compact: Path = typer.Option(None, "--compact", help="Write a compact copy of the run into this new folder "
                                                         "instead of training: the last checkpoint without its replay "
                                                         "and label store, the log and the recorded grasps (small "
                                                         "enough to commit; train-dqn --run on it resumes, with empty "
                                                         "buffers)."),
):
    """Train the DQN and the coordinators in the simulator (prioritised replay, target network, resumable)."""
    from dataclasses import replace

    from iosg_cli.models.device import check_device
    from iosg_cli.train.dqn import WINDOW, claimed_run, train_dqn
    from iosg_cli.errors import IosgError
    from iosg_cli.fileio import check_output_dir
    from iosg_cli.train.dqn_config import check_config, load_config, with_oracle_warm_start

    from iosg_cli.parallel.executor import ExecutorConfig

    if compact is not None:
        from iosg_cli.run_lock import folder_lock
        from iosg_cli.train.compact import compact_run

        with folder_lock(run, "train-dqn"):
            out = compact_run(run, compact)
        console.print(escape(f"compact copy of {run} in {out}"), highlight=False, soft_wrap=True)
        return
    executor = ExecutorConfig(backend, max(actors, 1), ray_address).validate()
    if actors == 0 and (backend != "local" or ray_address):
        raise IosgError("--backend and --ray-address choose where actors run", source="--backend",
                        fix="add --actors N")
    check_output_dir(run, "--run")               # a file there, or above it: said before any training
    check_device(device)
    if warm_start not in (None, "oracle"):
        raise IosgError(f"unknown warm start {warm_start!r}", source="--warm-start", fix="use --warm-start oracle")
    cfg = load_config(config) if (config or similarity or warm_start) else None
    if similarity:
        cfg = replace(cfg, similarity=similarity)
        check_config(cfg, "--similarity")
    if warm_start:
        cfg = with_oracle_warm_start(cfg, warm_start_iterations)
    given = config is not None or similarity is not None or warm_start is not None
    with claimed_run(run, cfg, seed, config_given=given) as (cfg, seed), progress_bar() as bar:
        task = bar.add_task("training DQN", total=cfg.total_iterations)

        def show(rec, trainer):
            rate = (sum(trainer.grasp_window) / len(trainer.grasp_window)) if trainer.grasp_window else 0.0
            bar.update(task, completed=rec.iteration,
                       description=f"{escape(rec.stage)} (target grasped {100 * rate:.0f} % of last {WINDOW} grasps)")

        summary = train_dqn(run, cfg, seed, device, max_iterations=iterations, progress=show, actors=actors,
                            executor=executor, alpha=actor_alpha)
    table = Table(title=escape(f"train-dqn {run}"))
    for col in ("iterations", "episodes", "stage", "grasps", f"target grasped (last {WINDOW})",
                f"coordinator accuracy (last {WINDOW})", "median s / iteration"):
        table.add_column(col)
    table.add_row(str(summary["iterations"]), str(summary["episodes"]),
                  escape(summary["stage"] + ("" if not summary["finished"] else " (done)")), str(summary["grasps"]),
                  fmt_rate(summary["target_grasp_rate_last_200"]),
                  fmt_rate(summary["coordinator_accuracy_last_200"]), fmt_num(summary["median_iteration_seconds"], 3))
    console.print(table)
    console.print(escape(f"checkpoints in {run / 'checkpoints'}; curves in {run / 'curves.png'}; log in "
                         f"{run / 'log.csv'}"), highlight=False, soft_wrap=True)
