"""Validation during ``iosg train-dqn``: ``eval-qmaps`` metrics of the DQN at checkpoints.

On the run's own validation scenes (``ValidationConfig``: generated training scenes with seeds apart
from the run's, never the evaluation scenes), the model's best distinct grasps and the oracle's
candidates are tried and undone; the AUC of Q_g for "held the target" and the top grasp's success are
appended to ``RUN/validation.csv`` and drawn in the curves.
"""

from __future__ import annotations

from pathlib import Path

import torch

from iosg_cli.train.dqn_config import DQNTrainConfig, training_scene_file

FIELDS = ("iteration", "grasp_auc", "top1_success", "top1_success_graspable", "top1_on_target", "states",
          "grasp_tries", "seconds")


def due(config: DQNTrainConfig, checkpoint_count: int) -> bool:
    every = config.validation.every
    return every > 0 and bool(config.validation.scenes) and checkpoint_count % every == 0


def validate(model, config: DQNTrainConfig, iteration: int) -> dict:
    """One validation row of ``model`` (the RNG states left as they were: training goes on unchanged)."""
    from iosg_cli.evaluation.qmaps import QmapEvalConfig, evaluate_qmaps

    v = config.validation
    files = [training_scene_file(name, None, "training config", f"validation.scenes[{k}]")
             for k, name in enumerate(v.scenes)]
    qcfg = QmapEvalConfig(trials=v.trials, seed=v.seed, tries=v.tries, pushes=0, oracle_tries=v.oracle_tries,
                          similarity=config.similarity, segmenter=config.segmenter,
                          similarity_model=config.similarity_model, coordinator=None)
    rng_state = torch.get_rng_state()
    was_training = model.training
    model.eval()
    try:
        report = evaluate_qmaps((model, None), files, qcfg)
    finally:
        torch.set_rng_state(rng_state)
        model.train(was_training)
    overall = report["overall"]
    row = {"iteration": iteration, "seconds": round(float(report.get("seconds", 0.0)), 2)}
    for key in FIELDS[1:-1]:
        row[key] = overall.get(key)
    return row


def read_rows(run_dir: Path) -> list[dict]:
    from iosg_cli.train.checkpoints import read_rows

    return read_rows(Path(run_dir) / "validation.csv")


def append_row(run_dir: Path, row: dict) -> None:
    from iosg_cli.train.checkpoints import write_rows

    write_rows(Path(run_dir) / "validation.csv", FIELDS, [*read_rows(run_dir), row])


def truncate(run_dir: Path, iteration: int) -> None:
    """Drop rows past ``iteration`` (an interrupted run's, after its last checkpoint)."""
    from iosg_cli.train.checkpoints import truncate_rows

    truncate_rows(Path(run_dir) / "validation.csv", FIELDS, iteration)


def curve_rows(run_dir: Path) -> list[dict]:
    """The rows as numbers for the curves (empty cells left out)."""
    out = []
    for r in read_rows(run_dir):
        row = {"iteration": int(r["iteration"])}
        for key in FIELDS[1:]:
            try:
                row[key] = float(r[key])
            except (TypeError, ValueError, KeyError):
                pass
        out.append(row)
    return out
