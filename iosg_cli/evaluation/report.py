"""Writing an evaluation report so that a failed write never loses the trials."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Callable

from iosg_cli.errors import IosgError
from iosg_cli.fileio import atomic_write_text, json_text, new_file_mode


def write_report(report: dict, out: str | Path) -> Path:
    """Write the JSON report atomically at ``out``.

    The report is turned into JSON once, before anything is written. If writing fails
    (the disk filled, the folder vanished), that text goes to a new file in the temporary
    folder and the error says where. A report holding a value JSON cannot express is not
    written at ``out``: it is saved in the temporary folder with such values as text.
    """
    try:
        text = json_text(report)
    except (TypeError, ValueError) as exc:
        kept = _keep(lambda: json_text(report, unknown_as_text=True))
        raise IosgError(f"the report could not be turned into JSON ({type(exc).__name__}: {exc}); nothing was "
                        f"written at {out}{kept}", source="--out",
                        fix="this is a bug in iosg: please report it with the saved file") from None
    try:
        return atomic_write_text(out, text)
    except OSError as exc:
        raise IosgError(f"could not write {out} ({exc.strerror or exc}){_keep(lambda: text)}", source="--out",
                        fix="choose a writable --out (and move the saved file there)") from None


def _keep(make_text: Callable[[], str]) -> str:
    """Save ``make_text()`` to a new file of our own in the temporary folder; the sentence that says where."""
    kept = None
    try:
        text = make_text()
        fd, kept = tempfile.mkstemp(prefix="iosg-results-", suffix=".json")
        os.close(fd)
        os.chmod(kept, new_file_mode())     # a plain open()'s mode (the atomic write keeps the placeholder's)
        atomic_write_text(kept, text)
    except (OSError, TypeError, ValueError):
        if kept is not None and os.path.exists(kept):
            os.unlink(kept)
        return "; the results could not be saved elsewhere either (the table above has the numbers)"
    return f"; the results were saved to {kept} instead"
