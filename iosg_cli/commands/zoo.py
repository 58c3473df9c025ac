"""iosg zoo: list, inspect, pull, verify and export checkpoints."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer
from rich.markup import escape
from rich.table import Table

from iosg_cli.commands.ui import console, progress_bar

app = typer.Typer(help="Pretrained checkpoints by name: list, info, pull, verify, export.", no_args_is_help=True)


def _where(entry) -> str:
    from iosg_cli.zoo.resolve import cached_files, shipped_files

    places = []
    if shipped_files(entry):
        places.append("shipped")
    if entry.hub is not None and cached_files(entry):
        places.append("cached")
    return ", ".join(places) or "not downloaded"


@app.command("list")
def list_models():
    """Every entry of the registry."""
    from iosg_cli.zoo.registry import load_registry, registry_path

    entries = load_registry()
    table = Table(title=f"zoo ({escape(str(registry_path()))})")
    for col in ("name", "kind", "description", "source", "available"):
        table.add_column(col)
    for e in entries.values():
        source = e.hub.repo_id + "@" + e.hub.revision if e.hub else "shipped"
        table.add_row(*map(escape, (e.name, e.kind, e.description, source, _where(e))))
    console.print(table)


@app.command("info")
def info(name: str = typer.Argument(...)):
    """Model card, metrics, files and whether they are cached."""
    from iosg_cli.zoo.registry import get_entry

    e = get_entry(name)
    say = {"highlight": False, "soft_wrap": True}
    console.print(f"[bold]{escape(e.name)}[/] ({escape(e.kind)}) — {escape(e.description)}", **say)
    console.print(escape(f"license: {e.license}\ncommand: {e.command}"), **say)
    if e.hub:
        console.print(escape(f"hub: {e.hub.repo_id} @ {e.hub.revision}" +
                             (f" / {e.hub.subfolder}" if e.hub.subfolder else "")), **say)
    if e.shipped:
        console.print(escape(f"shipped: {e.shipped}"), **say)
    console.print(f"available: {_where(e)}", **say)
    table = Table(title="files")
    table.add_column("file")
    table.add_column("sha256")
    for f in e.files:
        table.add_row(escape(f.path), f.sha256)
    console.print(table)
    metrics = Table(title="metrics")
    metrics.add_column("metric")
    metrics.add_column("value", justify="right")
    for k, v in e.metrics.items():
        metrics.add_row(escape(str(k)), escape(str(v)))
    console.print(metrics)


@app.command("pull")
def pull(name: str = typer.Argument(...), revision: Optional[str] = typer.Option(None, "--revision")):
    """Download an entry into the Hugging Face cache (nothing is fetched if a verified copy is shipped or cached)."""
    from iosg_cli.zoo.registry import get_entry
    from iosg_cli.zoo.resolve import check_hashes, cached_files, download, entry_folder, shipped_files

    e = get_entry(name)
    files, where = (shipped_files(e), "shipped") if revision is None else (None, "")
    if files is None:
        files, where = cached_files(e, revision), "hub cache"
    if files is None and e.hub is None:
        download(e, revision)              # raises why: shipped only (no revision to fetch), or shipped files missing
    if files is None:
        with progress_bar() as bar:
            task = bar.add_task(f"pulling {escape(name)}", total=len(e.files))
            files = download(e, revision, progress=lambda f: bar.advance(task))
        where = "downloaded"
    check_hashes(e, files, where)
    folder = escape(str(entry_folder(e, files)))
    if where == "shipped":
        console.print(f"{escape(name)}: shipped with iosg, {len(files)} file(s) verified (shipped) in {folder}; "
                      "nothing to download", highlight=False, soft_wrap=True)
    else:
        console.print(f"{escape(name)}: {len(files)} file(s) verified ({where}) in {folder}", highlight=False,
                      soft_wrap=True)


def _file_status(path: Path, sha256: str) -> tuple[str, bool]:
    """(status cell, ok) of one shipped or cached file."""
    from iosg_cli.zoo.resolve import sha256_file

    try:
        ok = sha256_file(path) == sha256
    except OSError as exc:
        return f"[red]UNREADABLE[/] ({escape(exc.strerror or str(exc))})", False
    return ("[green]ok" if ok else "[red]MISMATCH"), ok


@app.command("verify")
def verify():
    """Check the sha256 of every shipped or cached file; exit 1 on any mismatch."""
    from iosg_cli.zoo.registry import load_registry
    from iosg_cli.zoo.resolve import cached_files, shipped_files

    table = Table(title="zoo files")
    for col in ("name", "file", "location", "status"):
        table.add_column(col)
    bad = 0
    for e in load_registry().values():
        for where, files in (("shipped", shipped_files(e)), ("cache", cached_files(e) if e.hub else None)):
            if not files:
                continue
            for f in e.files:
                status, ok = _file_status(files[f.path], f.sha256)
                bad += not ok
                table.add_row(escape(e.name), escape(f.path), where, status)
    console.print(table)
    if bad:
        raise typer.Exit(1)


@app.command("export")
def export(run_dir: Path = typer.Argument(..., help="Training run folder (or a checkpoint folder)."),
           name: str = typer.Option(..., "--name"),
           out: Path = typer.Option(..., "--out", "-o", help="New (or empty) folder to write."),
           license: str = typer.Option("MIT", "--license"),
           force: bool = typer.Option(False, "--force", help="Replace a previous export at --out (a folder holding "
                                                             "only an export's own files); nothing else is deleted."),
           coordinators: Path = typer.Option(None, "--coordinators", help="A train-classifiers output whose "
                                             "coordinator/ and gti-coordinator/ replace the run's own in a bundle.")):
    """Make a zoo-ready folder: weights, README model card, registry snippet (registry-entry.yaml).

    A TSN run or checkpoint gives config.json + model.safetensors; a train-dqn run or checkpoints/<iteration>/
    folder gives a bundle (dqn/, coordinator/, gti-coordinator/, curves.png), without the trainer's files.
    An existing --out must be empty, or a previous export with --force; a folder that is or holds the run is refused.
    """
    from iosg_cli.zoo.export import export_run

    folder = export_run(run_dir, name, out, license, force=force, coordinators=coordinators)
    written = ", ".join(sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file()))
    console.print(escape(f"wrote {folder} ({written}); publish with 'huggingface-cli upload YOUR-ORG/{name} {folder}'"),
                  highlight=False, soft_wrap=True)
