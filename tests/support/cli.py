"""Running the installed ``iosg`` command and reading what it writes as a strict parser would."""

from __future__ import annotations

import json
import subprocess
import sys


def iosg(*args, **kw) -> subprocess.CompletedProcess:
    """``python -m iosg_cli ARGS`` in a new process, text output captured (``kw``: cwd, env, timeout)."""
    return subprocess.run([sys.executable, "-m", "iosg_cli", *args], capture_output=True, text=True, **kw)


def strict_loads(text: str):
    """json.loads that fails on NaN, Infinity and -Infinity (as strict JSON parsers do)."""
    def refuse(name):
        raise AssertionError(f"non-finite number {name} in the JSON text")

    return json.loads(text, parse_constant=refuse)
