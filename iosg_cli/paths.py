"""Where the data folders that ship with iosg are: the source checkout, or the installed package."""

from __future__ import annotations

from pathlib import Path

PACKAGE = Path(__file__).resolve().parent


def shipped_dir(checkout_name: str, installed_name: str, marker: str) -> Path:
    """``<repo>/<checkout_name>`` in a source checkout (it holds ``marker``), else ``iosg_cli/<installed_name>``."""
    checkout = PACKAGE.parent / checkout_name
    if (checkout / marker).exists() and (PACKAGE.parent / "pyproject.toml").is_file():
        return checkout
    return PACKAGE / installed_name
