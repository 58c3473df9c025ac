"""One writer per output folder: an OS lock on ``FOLDER/iosg.lock`` held while a command writes there.

The lock file holds the holder's pid, host, start time and command line, so a refused second
writer can say who holds the folder. The operating system releases the lock when the holder ends,
however it ends: a killed run leaves no stale lock behind. The file stays in a folder a run wrote
in (removing it could let two writers lock two different files); it is no output of the run and
never counts as the folder's content. POSIX systems lock with flock, Windows with msvcrt.locking.
"""

from __future__ import annotations

import errno
import json
import os
import shlex
import socket
import sys
import time
from contextlib import contextmanager
from datetime import datetime, timezone
from pathlib import Path

from iosg_cli.errors import IosgError
from iosg_cli.fileio import missing_folders, remove_empty_folders

try:
    import fcntl
except ImportError:               # Windows: msvcrt.locking
    fcntl = None

LOCK_FILE = "iosg.lock"
_BUSY = {errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK}
_held: set[Path] = set()          # the folders this process holds


def contents(folder: Path) -> list[Path]:
    """What ``folder`` holds, its lock file left out."""
    return [e for e in Path(folder).iterdir() if e.name != LOCK_FILE]


def refuse_foreign_folder(folder: Path, own: bool, option: str, is_file: str, foreign: str, fix: str,
                          list_held: bool = True) -> None:
    """Refuse an output folder path that is a file (``is_file``), and a folder that holds something but is not
    ``own`` (made by the command): ``foreign``, naming (``list_held``) the first few things it holds."""
    if folder.exists() and not folder.is_dir():
        raise IosgError(is_file, source=str(folder), fix=f"give a folder path for {option}")
    held = contents(folder) if folder.is_dir() else []
    if held and not own:
        if list_held:
            foreign += f" (it holds {', '.join(sorted(e.name for e in held)[:5])})"
        raise IosgError(foreign, source=str(folder), fix=fix)


def _command_line() -> str:
    """This process's command line as a user typed it (``iosg ...`` for the CLI, however started)."""
    args = list(sys.argv) or [""]
    first = Path(args[0])
    if first.name == "iosg" or (first.name == "__main__.py" and first.parent.name == "iosg_cli"):
        args[0] = "iosg"
    elif args[0] in ("-c", ""):
        args[0:1] = ["python", "-c"] if args[0] == "-c" else ["python"]
    return shlex.join(args)


def _holder(command: str) -> dict:
    return {"command": command, "pid": os.getpid(), "host": socket.gethostname(),
            "started": datetime.now(timezone.utc).astimezone().isoformat(timespec="seconds"),
            "command_line": _command_line()}


def read_holder(folder: Path) -> dict | None:
    """The holder written into ``folder``'s lock file; None when there is none (yet) or it is unreadable."""
    for _ in range(20):              # a holder writes itself right after taking the lock
        try:
            data = json.loads((Path(folder) / LOCK_FILE).read_text())
            if isinstance(data, dict):
                return data
        except (OSError, ValueError):
            pass
        time.sleep(0.05)
    return None


def _describe(holder: dict | None) -> str:
    if not holder:
        return "another process (it has not written its details)"
    return (f"pid {holder.get('pid')} on {holder.get('host')}, since {holder.get('started')}, "
            f"running: {holder.get('command_line') or holder.get('command')}")


def _open(path: Path) -> int:
    try:
        return os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError as exc:
        raise IosgError(f"cannot open the folder's lock file ({exc.strerror or exc})", source=str(path),
                        fix="move what stands there out of the way (iosg keeps its lock file there)") from None


WINDOWS_BYTE = 1 << 30            # Windows locks a byte range: one far past the holder's details (readable)


def _windows_lock(fd: int, mode) -> None:
    import msvcrt

    os.lseek(fd, WINDOWS_BYTE, os.SEEK_SET)
    msvcrt.locking(fd, getattr(msvcrt, mode), 1)


def _lock(fd: int, path: Path) -> bool:
    """Take the OS lock on ``fd`` without waiting; False when another open file holds it."""
    if fcntl is None:
        try:
            _windows_lock(fd, "LK_NBLCK")
        except OSError:
            return False
        return True
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as exc:
        if exc.errno in _BUSY:
            return False
        raise IosgError(f"the folder cannot be locked ({exc.strerror or exc})", source=str(path),
                        fix="use a folder on a local file system") from None
    return True


def _write_holder(fd: int, holder: dict) -> None:
    data = json.dumps(holder, indent=1).encode() + b"\n"
    os.ftruncate(fd, 0)
    os.lseek(fd, 0, os.SEEK_SET)
    os.write(fd, data)


@contextmanager
def folder_lock(folder: str | Path, command: str, option: str = "--run"):
    """Hold ``folder``'s lock for the block; a second writer (another process) is refused, naming the holder.

    ``command`` names the writer (e.g. ``train-dqn``), ``option`` the option that gave the folder. The
    folder is made when missing; one left holding nothing but the lock file (a run that failed before
    writing) loses it again, as do the folders made for it. A process may take a lock it holds again.
    """
    folder = Path(folder)
    key = folder.absolute().resolve()
    if key in _held:
        yield
        return
    made = missing_folders(folder / LOCK_FILE)
    folder.mkdir(parents=True, exist_ok=True)
    fd = _open(folder / LOCK_FILE)
    try:
        if not _lock(fd, folder / LOCK_FILE):
            holder = read_holder(folder)
            raise IosgError(f"another process is writing in this folder: {_describe(holder)}", source=str(folder),
                            fix=f"wait until that {holder.get('command', command) if holder else command} ends (or "
                                f"stop it), or give another {option} folder; nothing here was changed")
        _write_holder(fd, _holder(command))
        _held.add(key)
        try:
            yield
        finally:
            _held.discard(key)
            _release(folder, fd, made)
    finally:
        os.close(fd)


def _release(folder: Path, fd: int, made: list[Path]) -> None:
    """Clear the holder's details and let go; a folder left holding only the lock file loses it again."""
    os.ftruncate(fd, 0)
    if fcntl is None:                 # flock goes with the file's closing
        _windows_lock(fd, "LK_UNLCK")
    if not contents(folder):
        try:
            (folder / LOCK_FILE).unlink()
        except OSError:
            return
        remove_empty_folders(made)
