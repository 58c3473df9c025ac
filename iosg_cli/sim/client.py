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


@contextmanager
def _silenced_stdout():
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, ValueError, OSError):
        yield
        return
    sys.stdout.flush()
    saved = os.dup(fd)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
        yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)
        os.close(devnull)


def direct_client():
    """A new pybullet client in DIRECT mode (no GUI, no output)."""
    with _silenced_stdout():
        import pybullet as pb
        from pybullet_utils import bullet_client

        return bullet_client.BulletClient(connection_mode=pb.DIRECT)
