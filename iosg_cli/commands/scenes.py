"""iosg scenes: validate, render, list, generate and import scenes."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer
from rich.markup import escape
from rich.table import Table

from iosg_cli.commands.ui import console, err_console
from iosg_cli.errors import IosgError

app = typer.Typer(help="Validate, render, list, generate and import scene files.", no_args_is_help=True)


@app.command("validate")
def validate(paths: List[str] = typer.Argument(..., help="Scene files, folders, globs or shipped groups "
                                                         "(coordination, exploration, confusing, household, "
                                                         "training, all).")):
    """Check scene files against the schema; errors name the file, the field and the fix."""
    from iosg_cli.scene.loader import load_scene
    from iosg_cli.scene.shipped import scene_files

    files = scene_files(paths)
    failed = 0
    for f in files:
        try:
            scene = load_scene(f)
        except IosgError as exc:
            failed += 1
            err_console.print(f"[red]error[/] {escape(str(exc))}", highlight=False)   # user text may hold [brackets]
        except Exception as exc:  # noqa: BLE001 - one broken file must not stop the others being checked
            failed += 1
            err_console.print(f"[red]error[/] {escape(str(f))}: cannot be checked ({type(exc).__name__}: "
                              f"{escape(str(exc)[:200])})\n  fix: this is a bug in iosg; please report it with the file",
                              highlight=False)
        else:
            console.print(f"[green]ok[/]  {escape(str(f))}  ({scene.task}, {len(scene.objects)} objects"
                          f"{', generator' if scene.generator else ''})")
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
    from iosg_cli.fileio import check_output_file, refuse_input_as_output, write_png
    from iosg_cli.scene.loader import load_scene
    from iosg_cli.sim.env import TabletopEnv

    path = expand_scenes([scene])[0]
    refuse_input_as_output(out, [path], "--out")
    check_output_file(out, "--out")
    sc = load_scene(path)
    with TabletopEnv() as env:
        report = env.load(sc, np.random.default_rng(seed))
        obs = env.observe()
        truth = env.truth()
    extra = []
    if similarity:
        from iosg_cli.evaluation.record import similarity_tiles
        from iosg_cli.perception.pipeline import observation_reference, similarity_map

        result = similarity_map(obs, observation_reference(obs, truth=truth), segmenter, similarity, truth=truth)
        extra = similarity_tiles(result, obs)
        console.print(f"{len(result.segments)} segments; scores " +
                      ", ".join(f"{s:.2f}" for s in sorted(result.scores, reverse=True)[:8]))
    write_png(out, panel(obs, extra=extra))
    for name, dist in report.moved:
        console.print(f"[yellow]moved while settling[/] {name}: {100 * dist:.1f} cm")
    console.print(f"wrote {out}")


@app.command("list")
def list_scenes(group: Optional[str] = typer.Argument(None, help="coordination, exploration, confusing, household "
                                                                 "or training.")):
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


IMPORT_HELP = """Convert test cases of the prior work's text format (GTI or VPG) into scene YAML files.

Each case's poses orient that simulator's shape frame, whose axes are a signed
permutation P of the mesh file's axes: world = R * P * v + t. P is recovered per
mesh file, jointly over all the cases of the call, as the rotation under which
every object rests on the table or on another object without interpenetrating;
the report gives the chosen rotation of each mesh and what is still inconsistent.
ROTATION (for --mesh-frame) is a signed axis permutation giving the shape frame's
x,y,z in the file's axes, e.g. 'x,-z,y' (v' = (v_x, -v_z, v_y)), or 'identity'.
With one case, --out is the scene file; with several cases (or a folder of .txt
cases), --out is a folder that receives one CASE-NAME.yaml per case.
Each case's task (its success rule) is the one its file name says
(coordination-*.txt, exploration-*.txt); --task is needed for other names.
"""


@app.command("import-gti", help=IMPORT_HELP)
def import_gti(cases: List[Path] = typer.Argument(..., help="GTI / VPG test cases (.txt), or folders of them."),
               mesh_dir: Path = typer.Option(..., "--mesh-dir", help="Folder with the cases' mesh files."),
               out: Path = typer.Option(..., "--out", "-o", help="Scene YAML to write (a folder for several cases)."),
               task: Optional[str] = typer.Option(None, "--task", help="coordination, exploration or search-and-grasp "
                                                                        "(default: the task each case's file name "
                                                                        "says, e.g. exploration-03.txt)."),
               target: Optional[str] = typer.Option(None, "--target", help="Target line number (or colour in GTI "
                                                                            "cases) when no single object is coloured; "
                                                                            "VPG cases need the line number."),
               mesh_scale: float = typer.Option(1.0, "--mesh-scale", min=1e-4, max=100.0,
                                                help="Extra scale for the meshes (0.0001 to 100)."),
               mesh_frame: List[str] = typer.Option([], "--mesh-frame", metavar="MESH=ROTATION",
                                                    help="Use this rotation for a mesh file instead of recovering "
                                                         "it (repeatable), e.g. 3.obj=x,-z,y or 3.obj=identity."),
               as_is: bool = typer.Option(False, "--mesh-frame-as-is", help="Keep every mesh file's own axes "
                                                                            "(P = identity) unless --mesh-frame "
                                                                            "names it."),
               settle: bool = typer.Option(True, "--settle/--no-settle", help="Settle in pybullet and report moves.")):
    from iosg_cli.fileio import check_output_file, refuse_input_as_output
    from iosg_cli.scene.gti_import import (ImportOptions, find_case_files, import_gti_cases, mesh_files,
                                           output_paths, parse_gti_case, write_scene_files)
    from iosg_cli.scene.loader import load_scene

    files = find_case_files(cases)
    parsed = [parse_gti_case(f) for f in files]
    outputs = output_paths(files, out)
    inputs = files + mesh_files(parsed, mesh_dir)
    for path in outputs:
        refuse_input_as_output(path, inputs, "--out")
        check_output_file(path, "--out")
    options = ImportOptions(task=task, target=target, mesh_scale=mesh_scale, mesh_frames=tuple(mesh_frame),
                            as_is=as_is)
    with console.status(f"choosing mesh frames over {len(files)} case(s)"):
        result = import_gti_cases(parsed, mesh_dir, options, [o.parent for o in outputs])
    console.print(frames_table(result.frames))
    note = ambiguity_note(result.frames, len(files))
    if note:
        console.print(note, highlight=False)
    if result.frames.inconsistencies:
        table = Table(title="still inconsistent with these mesh frames")
        for col in ("case", "problem"):
            table.add_column(col)
        for item in result.frames.inconsistencies:
            table.add_row(Path(item.case).name, item.describe())
        console.print(table)
    else:
        console.print("consistent: every object rests on the table or another object, no interpenetration")
    write_scene_files(result.texts, outputs)     # all scenes passed the loader's checks in memory
    for path in outputs:
        loaded = load_scene(path)
        how = " (from the file name)" if task is None else ""
        console.print(f"wrote {path} ({len(loaded.objects)} objects, target {loaded.target().name}, "
                      f"task {loaded.task}{how})")
        if settle:
            _settle_report(loaded)


def frames_table(frames) -> Table:
    """The chosen rotation (file axes -> shape frame) of each mesh file."""
    table = Table(title="mesh frames (file axes -> shape frame)")
    for col in ("mesh", "rotation", "objects", "how", "also fits"):
        table.add_column(col)
    for choice in sorted(frames.choices.values(), key=lambda c: c.label):
        table.add_row(choice.label, choice.rotation.name, str(choice.objects), choice.how,
                      " ".join(a.name for a in choice.alternatives) or "-")
    return table


def ambiguity_note(frames, n_cases: int) -> str | None:
    """What decides the frames of the recovered meshes that other rotations fit as well, or None."""
    from iosg_cli.scene.gti_import import some_of

    loose = sorted(c.label for c in frames.choices.values() if c.how == "recovered" and c.alternatives)
    if not loose:
        return None
    which = escape(some_of(loose, 5))
    cases = "this case" if n_cases == 1 else f"these {n_cases} cases"
    return (f"ambiguous: other rotations of {which} fit {cases} as well (the 'also fits' column). "
            "Importing all the cases that use these meshes in one call (their folder) decides more frames "
            "than one case at a time; or fix a rotation with --mesh-frame MESH=ROTATION.")


def _settle_report(loaded) -> None:
    import numpy as np

    from iosg_cli.scene.schema import JitterSpec
    from iosg_cli.sim.env import TabletopEnv

    loaded.jitter = JitterSpec(0.0, 0.0)
    with TabletopEnv() as env:
        report = env.load(loaded, np.random.default_rng(0))
    if report.moved:
        table = Table(title=f"{loaded.name}: objects that moved more than 1 cm while settling")
        table.add_column("object")
        table.add_column("moved", justify="right")
        for name, dist in report.moved:
            table.add_row(name, f"{100 * dist:.1f} cm")
        console.print(table)
    else:
        console.print(f"{loaded.name} settled: no object moved more than 1 cm")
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
    from iosg_cli.fileio import check_output_file, refuse_input_as_output
    from iosg_cli.scene.gti_export import export_gti_case
    from iosg_cli.scene.loader import load_scene

    path = expand_scenes([scene])[0]
    refuse_input_as_output(out, [path], "--out")
    check_output_file(out, "--out")
    export_gti_case(load_scene(path), out, mesh_dir)
    console.print(f"wrote {out} (meshes in {mesh_dir})")
