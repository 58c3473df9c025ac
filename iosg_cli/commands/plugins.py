"""iosg plugins: the segmentation and similarity backends and the camera and robot drivers found through entry points."""

from __future__ import annotations

import warnings

import typer
from rich.markup import escape
from rich.table import Table

from iosg_cli.commands.ui import console

app = typer.Typer(help="List the segmentation and similarity backends and the camera and robot drivers (built-ins and plugins).",
                  no_args_is_help=True)


@app.command("list")
def list_plugins():
    """Every backend: its kind, name, where it came from, whether it loaded and how to select it."""
    from iosg_cli.perception.registry import plugin_report

    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        records = plugin_report(force=True)
    table = Table(title="backends and drivers (entry-point groups iosg.segmenters, iosg.similarity, "
                        "iosg.cameras, iosg.robots)")
    for col in ("kind", "name", "from", "status", "select with"):
        table.add_column(col, overflow="fold")           # narrow terminals wrap, never cut a name
    styles = {"loaded": "[green]loaded", "failed": "[red]failed (see below)", "skipped": "[yellow]skipped: name taken"}
    for r in records:
        origin = "built-in" if r.distribution == "iosg" else f"plugin {r.distribution}"
        table.add_row(escape(r.kind), escape(r.name), escape(origin), styles.get(r.status, escape(r.status)),
                      escape(r.selected_as))
    console.print(table)
    for r in records:
        if r.status in ("failed", "skipped"):
            console.print(f"[red]{r.status}[/] " + escape(f"{r.kind} {r.name} ({r.value}, from {r.distribution}): "
                                                          f"{r.error}"), soft_wrap=True, highlight=False)
    console.print("Built-ins keep their names; any entry can also be selected as DISTRIBUTION:NAME "
                  "(e.g. --similarity iosg:tsn, --robot iosg:tcp-json).", highlight=False)
