"""User-facing errors: every one names where the problem is and how to fix it."""

from __future__ import annotations


class IosgError(Exception):
    """An error caused by user input (a file, a field, an option).

    ``source`` is the file or option, ``field`` the dotted path inside it and
    ``fix`` one sentence saying what to do.
    """

    def __init__(self, message: str, *, source: str | None = None, field: str | None = None,
                 fix: str | None = None):
        self.message = message
        self.source = source
        self.field = field
        self.fix = fix
        super().__init__(str(self))

    def __str__(self) -> str:
        where = ""
        if self.source:
            where = f"{self.source}"
        if self.field:
            where = f"{where}: {self.field}" if where else self.field
        text = f"{where}: {self.message}" if where else self.message
        if self.fix:
            text += f"\n  fix: {self.fix}"
        return text


class SceneError(IosgError):
    """A scene file that cannot be used."""


class SimulationError(IosgError):
    """The simulator could not be set up (missing mesh, bad URDF)."""
