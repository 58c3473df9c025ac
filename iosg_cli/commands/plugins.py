"""iosg plugins: the segmentation and similarity backends found through entry points."""

from __future__ import annotations

import warnings

import typer
from rich.table import Table

from iosg_cli.commands.ui import console

app = typer.Typer(help="List the segmentation and similarity backends (built-ins and installed plugins).",
                  no_args_is_help=True)


@app.command("list")
def list_plugins():
    """Every backend: its kind, name, where it came from and whether it loaded."""
    from iosg_cli.perception.registry import plugin_report

    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        records = plugin_report(force=True)
    table = Table(title="backends (entry-point groups iosg.segmenters, iosg.similarity)")
    for col in ("kind", "name", "from", "entry point", "status"):
        table.add_column(col)
    for r in records:
        origin = "built-in" if r.distribution == "iosg" else f"plugin {r.distribution}"
        status = "[green]loaded" if r.loaded else "[red]failed (see below)"
        table.add_row(r.kind, r.name, origin, r.value, status)
    console.print(table)
    for r in records:
        if not r.loaded:
            console.print(f"[red]failed[/] {r.kind} {r.name} ({r.value}, from {r.distribution}): {r.error}",
                          soft_wrap=True, highlight=False)
