"""iosg scenes: validate, render, list, generate and import scenes."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer
from rich.table import Table

from iosg_cli.commands.ui import console, err_console
from iosg_cli.errors import IosgError

app = typer.Typer(help="Validate, render, list, generate and import scene files.", no_args_is_help=True)


@app.command("validate")
def validate(paths: List[str] = typer.Argument(..., help="Scene files, folders or globs.")):
    """Check scene files against the schema; errors name the file, the field and the fix."""
    from iosg_cli.scene.loader import find_scene_files, load_scene

    files = find_scene_files(paths)
    failed = 0
    for f in files:
        try:
            scene = load_scene(f)
            console.print(f"[green]ok[/]  {f}  ({scene.task}, {len(scene.objects)} objects"
                          f"{', generator' if scene.generator else ''})")
        except IosgError as exc:
            failed += 1
            err_console.print(f"[red]error[/] {exc}")
    if failed:
        err_console.print(f"{failed} of {len(files)} scene file(s) are invalid")
        raise typer.Exit(1)


@app.command("render")
def render(scene: str = typer.Argument(..., help="A scene file or shipped scene name."),
           out: Path = typer.Option(..., "--out", "-o", help="PNG file to write."),
           seed: int = typer.Option(0, "--seed", help="Seed for jitter, generators and the reference pose."),
           similarity: Optional[str] = typer.Option(None, "--similarity", help="Also show the similarity map S "
                                                                               "of this backend (tsn, color-hist, ...)."),
           segmenter: str = typer.Option("depth", "--segmenter", help="Segmenter used with --similarity.")):
    """Picture of the settled scene: camera image, colour and depth heightmaps, reference image (and S)."""
    import numpy as np

    from iosg_cli.commands.eval import expand_scenes
    from iosg_cli.evaluation.record import panel
    from iosg_cli.fileio import write_png
    from iosg_cli.scene.loader import load_scene
    from iosg_cli.sim.env import TabletopEnv

    path = expand_scenes([scene])[0]
    sc = load_scene(path)
    with TabletopEnv() as env:
        report = env.load(sc, np.random.default_rng(seed))
        obs = env.observe()
    extra = []
    if similarity:
        from iosg_cli.evaluation.record import similarity_tiles
        from iosg_cli.perception.pipeline import observation_reference, similarity_map

        result = similarity_map(obs, observation_reference(obs), segmenter, similarity)
        extra = similarity_tiles(result, obs)
        console.print(f"{len(result.segments)} segments; scores " +
                      ", ".join(f"{s:.2f}" for s in sorted(result.scores, reverse=True)[:8]))
    write_png(out, panel(obs, extra=extra))
    for name, dist in report.moved:
        console.print(f"[yellow]moved while settling[/] {name}: {100 * dist:.1f} cm")
    console.print(f"wrote {out}")


@app.command("list")
def list_scenes(group: Optional[str] = typer.Argument(None, help="coordination, exploration, confusing or training.")):
    """List the scenes shipped with iosg."""
    from iosg_cli.scene.loader import load_scene
    from iosg_cli.scene.shipped import GROUPS, shipped_root

    table = Table(title=f"shipped scenes ({shipped_root()})")
    for col in ("group", "name", "task", "objects", "description"):
        table.add_column(col)
    for g in ([group] if group else GROUPS):
        for f in sorted((shipped_root() / g).glob("*.yaml")):
            sc = load_scene(f)
            table.add_row(g, sc.name, sc.task, str(len(sc.objects)) if sc.objects else "random", sc.description)
    console.print(table)


@app.command("import-gti")
def import_gti(case: Path = typer.Argument(..., help="A GTI / VPG test case (.txt)."),
               mesh_dir: Path = typer.Option(..., "--mesh-dir", help="Folder with the case's mesh files."),
               out: Path = typer.Option(..., "--out", "-o", help="Scene YAML to write."),
               task: str = typer.Option("coordination", "--task", help="coordination, exploration or search-and-grasp."),
               target: Optional[str] = typer.Option(None, "--target", help="Target line number or colour, when the "
                                                                            "case has several coloured objects."),
               mesh_scale: float = typer.Option(1.0, "--mesh-scale", help="Extra scale for the meshes."),
               settle: bool = typer.Option(True, "--settle/--no-settle", help="Settle in pybullet and report moves.")):
    """Convert a test case of the prior work's text format into a scene YAML."""
    import numpy as np

    from iosg_cli.fileio import atomic_write_text
    from iosg_cli.scene.gti_import import gti_scene
    from iosg_cli.scene.loader import dump_scene, load_scene

    scene = gti_scene(case, mesh_dir, task=task, target=target, out_dir=out.parent, mesh_scale=mesh_scale)
    atomic_write_text(out, dump_scene(scene))
    loaded = load_scene(out)
    console.print(f"wrote {out} ({len(loaded.objects)} objects, target {loaded.target().name}, task {task})")
    if settle:
        from iosg_cli.sim.env import TabletopEnv
        from iosg_cli.scene.schema import JitterSpec

        loaded.jitter = JitterSpec(0.0, 0.0)
        with TabletopEnv() as env:
            report = env.load(loaded, np.random.default_rng(0))
        if report.moved:
            table = Table(title="objects that moved more than 1 cm while settling")
            table.add_column("object")
            table.add_column("moved", justify="right")
            for name, dist in report.moved:
                table.add_row(name, f"{100 * dist:.1f} cm")
            console.print(table)
        else:
            console.print("settled: no object moved more than 1 cm")
        for anomaly in report.anomalies:
            err_console.print(f"[yellow]warning[/] {anomaly.object}: {anomaly.kind} {anomaly.detail}")


@app.command("generate")
def generate(kind: str = typer.Argument(..., help="coordination, exploration or confusing."),
             out_dir: Path = typer.Option(..., "--out-dir", "-o", help="Folder for the scene files."),
             count: int = typer.Option(4, "--count", "-n", min=1),
             seed: int = typer.Option(0, "--seed"),
             prefix: Optional[str] = typer.Option(None, "--prefix", help="File name prefix (default: the kind).")):
    """Generate test cases of a kind, each checked in the simulator (target visibility as the kind demands)."""
    from iosg_cli.fileio import atomic_write_text
    from iosg_cli.scene.cases import build_cases
    from iosg_cli.scene.loader import dump_scene

    with console.status(f"building {count} {kind} case(s)"):
        scenes = build_cases(kind, count, seed, prefix)
    for scene in scenes:
        path = out_dir / f"{scene.name}.yaml"
        atomic_write_text(path, dump_scene(scene))
        console.print(f"wrote {path}: {scene.description}")


@app.command("export-gti")
def export_gti(scene: str = typer.Argument(..., help="A scene file or shipped scene name."),
               out: Path = typer.Option(..., "--out", "-o", help="Case file (.txt) to write."),
               mesh_dir: Path = typer.Option(..., "--mesh-dir", help="Folder for the block meshes it uses.")):
    """Write a scene of project blocks in the GTI / VPG test-case format (with its meshes)."""
    from iosg_cli.commands.eval import expand_scenes
    from iosg_cli.scene.gti_export import export_gti_case
    from iosg_cli.scene.loader import load_scene

    path = expand_scenes([scene])[0]
    export_gti_case(load_scene(path), out, mesh_dir)
    console.print(f"wrote {out} (meshes in {mesh_dir})")
