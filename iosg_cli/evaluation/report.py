"""Writing an evaluation report so that a failed write never loses the trials."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from iosg_cli.errors import IosgError
from iosg_cli.fileio import atomic_write_json


def write_report(report: dict, out: str | Path) -> Path:
    """Write the JSON report atomically at ``out``.

    If that fails (the disk filled, the folder vanished), the report goes to a new
    file in the temporary folder and the error says where it is.
    """
    try:
        return atomic_write_json(out, report)
    except OSError as exc:
        reason = exc.strerror or str(exc)
        try:
            fd, kept = tempfile.mkstemp(prefix="iosg-results-", suffix=".json")   # a new file of our own
            os.close(fd)
            atomic_write_json(kept, report)
            saved = f"; the results were saved to {kept} instead"
        except OSError:
            saved = "; they could not be saved elsewhere either (the table above has the numbers)"
        raise IosgError(f"could not write {out} ({reason}){saved}", source="--out",
                        fix="choose a writable --out (and move the saved file there)") from None
