"""Opening pybullet clients quietly (the C library prints to stdout on connect)."""

from __future__ import annotations

import os
import sys
from contextlib import contextmanager



def mute_native_stdout() -> None:
    """Send file descriptor 1 to /dev/null from now on.

    pybullet's C code prints (its build time, 'argv[0]=') into a buffer that
    is flushed when the process exits; command-line entry points call this
    after their own output so those lines never reach the user.
    """
    try:
        sys.stdout.flush()
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.close(devnull)
    except (OSError, ValueError):
        pass


def pybullet_module():
    """The pybullet module, imported with its build-time banner silenced."""
    if "pybullet" not in sys.modules:
        with _silenced_stdout():
            import pybullet  # noqa: F401
    return sys.modules["pybullet"]


@contextmanager
def _silenced_stdout():
    """Silence file descriptors 1 and 2 (C-level prints) for the duration of the block."""
    saved = []
    try:
        sys.stdout.flush()
        sys.stderr.flush()
        devnull = os.open(os.devnull, os.O_WRONLY)
        for fd in (1, 2):
            saved.append((fd, os.dup(fd)))
            os.dup2(devnull, fd)
        os.close(devnull)
    except (OSError, ValueError, AttributeError):
        for fd, copy in saved:
            os.dup2(copy, fd)
            os.close(copy)
        yield
        return
    try:
        yield
    finally:
        for fd, copy in saved:
            os.dup2(copy, fd)
            os.close(copy)


def fast_call(client, name: str):
    """``client.<name>`` bound once: BulletClient wraps every call anew (a few microseconds each), which counts
    in loops that query every object at every step. Falls back to the attribute for other clients."""
    import functools

    cid = getattr(client, "_client", None)
    module = sys.modules.get("pybullet")
    if cid is None or module is None or not hasattr(module, name):
        return getattr(client, name)
    return functools.partial(getattr(module, name), physicsClientId=cid)


def direct_client():
    """A new pybullet client in DIRECT mode (no GUI, no output)."""
    with _silenced_stdout():
        import pybullet as pb
        from pybullet_utils import bullet_client

        return bullet_client.BulletClient(connection_mode=pb.DIRECT)
