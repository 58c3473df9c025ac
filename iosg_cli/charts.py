"""Charts with matplotlib, without pyplot: each figure has its own Agg canvas (no display, no global state, safe in
threads), and is written as a PNG atomically (a temporary file beside the target, then a rename)."""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np

from iosg_cli.fileio import atomic_write_bytes

DPI = 100


def new_figure(size_px: tuple[int, int], dpi: int = DPI):
    """A blank matplotlib Figure of ``size_px`` (width, height) pixels with its own Agg canvas."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    width, height = (int(v) for v in size_px)
    if width < 50 or height < 50:
        raise ValueError(f"a chart needs at least 50 x 50 pixels, got {width} x {height}")
    fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def write_figure(fig, path: str | Path) -> Path:
    """``fig`` as a PNG of exactly its pixel size at ``path``, written atomically."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=fig.dpi, facecolor="white", metadata={"Software": "iosg (matplotlib)"})
    return atomic_write_bytes(path, buf.getvalue())


def number(value) -> float:
    """``value`` (a number, or a CSV cell: '', 'nan', None) as a float; NaN when it is not a number."""
    if value is None or isinstance(value, (bytes, bytearray)):
        return math.nan
    if isinstance(value, str):
        value = value.strip()
        if not value:
            return math.nan
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def trailing_mean(values: np.ndarray, window: int) -> np.ndarray:
    """Mean over the last ``window`` values at each point (fewer at the start)."""
    values = np.asarray(values, dtype=float)
    if len(values) == 0:
        return values
    window = max(int(window), 1)
    c = np.cumsum(np.insert(values, 0, 0.0))
    idx = np.arange(1, len(values) + 1)
    lo = np.maximum(idx - window, 0)
    return (c[idx] - c[lo]) / (idx - lo)


def note(ax, text: str) -> None:
    """A grey message in the middle of an empty panel."""
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", color="0.4")
