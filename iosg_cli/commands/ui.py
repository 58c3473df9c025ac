"""Shared rich output helpers for the commands."""

from __future__ import annotations

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

console = Console()
if not console.is_terminal:      # files and pipes: room for the whole results table
    console = Console(width=120)
err_console = Console(stderr=True, soft_wrap=True)


def progress_bar() -> Progress:
    return Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                    TimeElapsedColumn(), TimeRemainingColumn(), console=err_console, transient=False)


def fmt_rate(value) -> str:
    return "-" if value is None else f"{100 * value:.1f} %"


def fmt_num(value, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f}"
