"""iosg eval-similarity: how often the true target's segment scores highest in whole scenes."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer
from rich.markup import escape
from rich.table import Table

from iosg_cli.commands.ui import console, fmt_num, fmt_rate, progress_bar
from iosg_cli.errors import IosgError


def eval_similarity_command(
    scenes: List[str] = typer.Argument(..., help="Scene files, folders, globs or shipped groups (household, "
                                                 "confusing, coordination, ...)."),
    segmenter: str = typer.Option("depth", "--segmenter", help="Segmenter backend (depth, oracle, a plugin)."),
    similarity: str = typer.Option("tsn", "--similarity", help="Similarity backend (tsn, color-hist, a plugin)."),
    model: Optional[str] = typer.Option(None, "--model", help="Checkpoint for --similarity tsn: a folder or "
                                                              "zoo:NAME (default: zoo:tsn-default)."),
    trials: int = typer.Option(10, "--trials", "-n", min=1, help="Trials per scene (per-trial seeds as iosg eval)."),
    seed: int = typer.Option(0, "--seed"),
    out: Path = typer.Option(Path("similarity_eval.json"), "--out", "-o", help="JSON report to write."),
    pictures: Optional[Path] = typer.Option(Path("similarity_pictures"), "--pictures",
                                            help="New (or empty) folder for one PNG per scene: S painted on the "
                                                 "camera image, scores on the segments, the target outlined."),
    no_pictures: bool = typer.Option(False, "--no-pictures", help="Write no pictures."),
    force: bool = typer.Option(False, "--force", help="Replace an earlier --pictures folder of this command."),
):
    """Scene-level matching as the policy sees it: the target's rank among the segmenter's segments, per scene."""
    from iosg_cli.commands.eval import expand_scenes
    from iosg_cli.evaluation.inputs import similarity_model_inputs
    from iosg_cli.evaluation.report import write_report
    from iosg_cli.evaluation.similarity_eval import (PICTURES_MARKER, SimilarityEvalConfig, evaluate_similarity,
                                                     is_previous_pictures)
    from iosg_cli.fileio import (atomic_write_json, check_output_file, check_replaceable_folder, discard_folder,
                                 is_within, missing_folders, move_folder_into_place, new_folder_beside,
                                 refuse_input_as_output)
    from iosg_cli.perception import SEGMENTERS, SIMILARITY

    SIMILARITY.get(similarity)
    SEGMENTERS.get(segmenter)
    files = expand_scenes(scenes)
    refuse_input_as_output(out, [*files, *similarity_model_inputs(similarity, model)], "--out")
    check_output_file(out, "--out")
    folder = None if no_pictures else pictures
    replace = False
    if folder is not None:
        if is_within(out.expanduser().resolve(), folder.expanduser().resolve()):
            raise IosgError(f"the report {out} would lie inside the pictures folder {folder}", source="--out",
                            fix="write the report outside the --pictures folder")
        replace = check_replaceable_folder(folder, force, is_previous_pictures, "eval-similarity pictures folder",
                                           "eval-similarity pictures folder", "give a new (or empty) folder",
                                           option="--pictures")
    cfg = SimilarityEvalConfig(segmenter=segmenter, similarity=similarity, model=model, trials=trials, seed=seed)
    made = missing_folders(folder) if folder is not None else []
    tmp = new_folder_beside(folder, "pictures") if folder is not None else None
    try:
        with progress_bar() as bar:
            task = bar.add_task(f"{escape(similarity)} on {len(files)} scene(s)", total=len(files) * trials)
            report = evaluate_similarity(files, cfg, tmp, progress=lambda r: bar.advance(task))
        console.print(ranking_table(report))
        write_report(report, out)
        if tmp is not None:
            atomic_write_json(tmp / PICTURES_MARKER, {"command": "eval-similarity", "config": report["config"],
                                                      "scenes": [c["scene"] for c in report["cases"]]})
            move_folder_into_place(tmp, folder, replace)
    except BaseException:
        if tmp is not None and tmp.exists():
            discard_folder(tmp, made)
        raise
    console.print(escape(f"wrote {out}" + (f", pictures in {folder}" if folder is not None else "")),
                  highlight=False, soft_wrap=True)


def ranking_table(report: dict) -> Table:
    cfg = report["config"]
    table = Table(title=f"target ranked first: {escape(cfg['similarity'])} on {escape(cfg['segmenter'])} segments "
                        f"({cfg['trials']} trials per scene)")
    for col in ("scene", "ranked", "hidden", "no segment", "top-1", "mean rank", "segments", "margin"):
        table.add_column(col)
    for c in [*report["cases"], {"scene": "overall", **report["overall"]}]:
        table.add_row(escape(c["scene"]), str(c["ranked"]), str(c["hidden"]), str(c["no_target_segment"]),
                      fmt_rate(c["top1"]), fmt_num(c["mean_rank"]), fmt_num(c["mean_segments"], 1),
                      fmt_num(c["median_margin"]))
    return table
