"""iosg gen-data: render the one-shot matching dataset."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import List, Optional

import typer
from rich.markup import escape

from iosg_cli.commands.ui import console, progress_bar


def gen_data_command(
    out: Path = typer.Option(..., "--out", "-o", help="Dataset folder (index.json + objects/)."),
    objects: List[Path] = typer.Option([], "--objects", help="Extra object folder: one sub-folder per object with a "
                                                              ".urdf (YCB layout) or one mesh file per object; "
                                                              "it becomes a split named after the folder."),
    objects_split: Optional[str] = typer.Option(None, "--objects-split", help="Split name for --objects."),
    untextured: bool = typer.Option(False, "--untextured", help="Paint the --objects folders' objects one plain "
                                                                "grey (split '<split>-untextured'): shape only."),
    ycb: List[Path] = typer.Option([], "--ycb", help="Scanned household objects in the YCB layout (one sub-folder "
                                                      "per object with a model.urdf), added to the known families "
                                                      "as family 'ycb' (train / val / test by object) with plain "
                                                      "twins 'ycb-plain' (test twins: split 'untextured')."),
    only_objects: bool = typer.Option(False, "--only-objects", help="Render only the --objects folders."),
    views: Optional[int] = typer.Option(None, "--views", min=1, help="Clutter views per object (default 10). A "
                                                                     "rerun into a dataset keeps its settings."),
    refs: Optional[int] = typer.Option(None, "--refs", min=1, help="Reference images per object (default 3)."),
    crop_size: Optional[int] = typer.Option(None, "--crop-size", min=16, max=256, help="Default 32."),
    random_urdfs: int = typer.Option(150, "--random-urdfs", min=0, help="pybullet_data random_urdfs in the known families."),
    patched: int = typer.Option(150, "--patched", min=0, help="random_urdfs with random patch textures (known)."),
    novel: int = typer.Option(80, "--novel", min=0, help="random_urdfs with noise textures (the novel split)."),
    limit: Optional[int] = typer.Option(None, "--limit", min=1, help="At most this many objects (tiny datasets)."),
    workers: int = typer.Option(1, "--workers", "-w", min=1, help="Parallel workers (processes, or Ray tasks)."),
    backend: str = typer.Option("local", "--backend", help="local (processes on this machine) or ray "
                                                           "(pip install 'iosg[ray]'); the same files either way."),
    ray_address: Optional[str] = typer.Option(None, "--ray-address", help="Ray cluster to join ('auto', HOST:PORT); "
                                                                          "default: start a local Ray instance."),
    seed: Optional[int] = typer.Option(None, "--seed", help="Default 0."),
):
    """Render segment crops and reference images of every object; splits by object; resumable."""
    from collections import Counter

    from iosg_cli.data.catalog import builtin_catalog, scanned_catalog, user_catalog
    from iosg_cli.data.gendata import GenDataConfig, check_dataset_folder, dataset_recipe, generate
    from iosg_cli.fileio import check_output_dir

    from iosg_cli.parallel.executor import ExecutorConfig

    executor = ExecutorConfig(backend, workers, ray_address).validate()
    check_output_dir(out, "--out")                  # a file there, or above it: said before any rendering
    catalog = [] if only_objects else builtin_catalog(random_urdfs, novel, patched)
    if not only_objects:
        for k, folder in enumerate(ycb):
            catalog += scanned_catalog(folder, "ycb" if k == 0 else f"ycb{k + 1}")
    for folder in objects:
        catalog += user_catalog(folder, objects_split, untextured=untextured)
    if limit:
        catalog = catalog[:limit]
    defaults = asdict(GenDataConfig())
    saved = {k: v for k, v in (dataset_recipe(out) or {}).items() if k in defaults}   # a rerun keeps the dataset's
    given = {"views_per_object": views, "refs_per_object": refs, "crop_size": crop_size, "seed": seed}
    cfg = GenDataConfig(**{**defaults, **saved, **{k: v for k, v in given.items() if v is not None}})
    check_dataset_folder(out, cfg)                  # a foreign folder, other settings: said before rendering
    with progress_bar() as bar:
        task = bar.add_task(f"rendering {len(catalog)} objects", total=len(catalog))
        index = generate(out, catalog, cfg, workers, progress=lambda e: bar.advance(task), executor=executor)
    counts = Counter(e["split"] for e in index["objects"] if e.get("views"))
    skipped = [e["id"] for e in index["objects"] if not e.get("views")]
    console.print(escape(f"wrote {out / 'index.json'}: " + ", ".join(f"{s} {n}" for s, n in sorted(counts.items())) +
                         (f"; {len(skipped)} object(s) never visible enough: {', '.join(skipped[:5])}"
                          if skipped else "")), highlight=False, soft_wrap=True)
