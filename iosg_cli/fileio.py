"""Atomic file writes: results appear whole or not at all."""

from __future__ import annotations

import errno
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np


def _default_file_mode(path: Path) -> int:
    """The existing file's mode, else 0666 less the process umask."""
    if path.exists():
        return path.stat().st_mode & 0o7777
    return 0o666 & ~current_umask()


def current_umask() -> int:
    """The process umask, read without changing it where the system allows (Linux)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    umask = os.umask(0o022)
    os.umask(umask)
    return umask


def _temporary_beside(path: Path, folder: Path) -> tuple[int, str]:
    """A new temporary file in ``folder`` named after ``path`` (as long as the one an atomic write uses)."""
    return tempfile.mkstemp(dir=folder, prefix=f".{path.name}.", suffix=".tmp")


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = _temporary_beside(path, path.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
        os.chmod(tmp, _default_file_mode(path))   # mkstemp makes 0600; give the mode a plain open() would
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


def _json_default(value: Any):
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def _json_default_as_text(value: Any):
    try:
        return _json_default(value)
    except TypeError:
        return f"<{type(value).__name__}: {value!r}>"


def json_text(payload: Any, unknown_as_text: bool = False) -> str:
    """``payload`` as indented JSON (numpy values and paths included).

    A value JSON cannot express raises TypeError (ValueError for a circular reference), or with
    ``unknown_as_text`` is written as the text ``<type: repr>``.
    """
    default = _json_default_as_text if unknown_as_text else _json_default
    return json.dumps(payload, indent=2, default=default) + "\n"


def atomic_write_json(path: str | Path, payload: Any) -> Path:
    return atomic_write_text(path, json_text(payload))


def atomic_write_texts(files: list[tuple[Path, str]]) -> None:
    """Write text files atomically, one by one; if a write fails, the files and folders this call created go again."""
    folders: list[Path] = []
    for path, _ in files:
        folder = Path(path).absolute().parent
        while not folder.exists() and folder not in folders:
            folders.append(folder)
            folder = folder.parent
    created: list[Path] = []
    try:
        for path, text in files:
            new = not Path(path).exists()
            atomic_write_text(path, text)
            if new:
                created.append(Path(path))
    except BaseException:
        for path in created:
            path.unlink(missing_ok=True)
        for folder in sorted(folders, key=lambda f: len(f.parts), reverse=True):
            if folder.is_dir() and not any(folder.iterdir()):
                folder.rmdir()
        raise


def write_png(path: str | Path, image: np.ndarray) -> Path:
    """Write an RGB (or grey) uint8 image as PNG, atomically."""
    import cv2

    image = np.asarray(image)
    if image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
    ok, buf = cv2.imencode(".png", image)
    if not ok:
        raise IOError(f"could not encode PNG for {path}")
    return atomic_write_bytes(path, buf.tobytes())


def is_within(path: Path, folder: Path) -> bool:
    """True when ``path`` is ``folder`` or lies below it (compare resolved paths)."""
    return path == folder or folder in path.parents


def refuse_input_as_output(out: str | Path, inputs, option: str = "--out") -> None:
    """Raise a clear error when an output path is one of the inputs (or a folder holding one).

    ``inputs`` are files or folders the command reads; the output may be neither
    an input itself, nor inside an input folder's files, nor a folder containing an input.
    """
    from iosg_cli.errors import IosgError

    target = Path(out).expanduser().resolve()
    for item in inputs:
        if item is None:
            continue
        source = Path(item).expanduser().resolve()
        if target == source or (source.is_file() and is_within(source, target)):
            raise IosgError(f"the output would replace the input {item}", source=option,
                            fix=f"choose another path for {option}; inputs are never overwritten")


def check_output_file(path: str | Path, option: str = "--out") -> Path:
    """Check, before any work starts, that a file can be written at ``path``.

    Nothing is left behind (a temporary probe file is removed). Raises a clear error naming the option and the fix.
    """
    from iosg_cli.errors import IosgError

    path = Path(path).expanduser()
    try:
        _check_output_file(path, option)
    except OSError as exc:                         # e.g. a name too long for the file system
        fix = ("choose a shorter file name" if exc.errno == errno.ENAMETOOLONG
               else "choose a writable location for the output")
        raise IosgError(f"cannot write {path} ({exc.strerror or exc})", source=option, fix=fix) from None
    return path


def _check_output_file(path: Path, option: str) -> None:
    from iosg_cli.errors import IosgError

    if path.is_dir():
        raise IosgError(f"{path} is a folder, not a file", source=option, fix="give a file name for the output")
    parent = path.parent.resolve()
    probe = parent
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise IosgError(f"{probe} is a file, so {parent} cannot be created", source=option,
                        fix="choose an output path whose folders can be created")
    # a real probe, named like the write's temporary file (so a name too long shows): as root, os.access says
    # yes even for /proc
    fd, tmp = _temporary_beside(path, probe)
    os.close(fd)
    os.unlink(tmp)
    if path.exists() and not os.access(path, os.W_OK):
        raise IosgError(f"{path} is not writable", source=option, fix="choose a writable output file")


def check_replaceable_folder(out: Path, force: bool, is_previous, replace_what: str, previous_name: str,
                             fix_new: str, detail: str = "") -> bool:
    """Refuse an ``--out`` folder a command may not write; True when it replaces the command's own earlier output.

    A new or empty folder is fine; a link or a file is refused; a non-empty folder needs ``force`` and
    ``is_previous(out)`` (made by the same command), since iosg never deletes what it did not write.
    """
    from iosg_cli.errors import IosgError

    if out.is_symlink():
        raise IosgError(f"{out} is a link", source="--out", fix=fix_new)
    if not out.exists():
        return False
    if not out.is_dir():
        raise IosgError(f"{out} is a file, not a folder", source="--out", fix=fix_new)
    if not any(out.iterdir()):
        return False
    if not force:
        raise IosgError(f"{out} exists and is not empty", source="--out",
                        fix=f"give a new folder, or add --force to replace a previous {replace_what}")
    if not is_previous(out):
        held = ", ".join(sorted(e.name for e in out.iterdir())[:5])
        raise IosgError(f"{out} is not a previous {previous_name} (it holds {held}){detail}", source="--out",
                        fix=f"{fix_new}; iosg does not delete what it did not write")
    return True


def move_folder_into_place(tmp: Path, out: Path, replace: bool) -> None:
    """Rename a finished folder to ``out``; a previous output there goes only once the new one is in place."""
    if not replace:
        if out.is_dir():
            out.rmdir()                         # empty (checked): rename needs the name free
        os.rename(tmp, out)
        return
    backup = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.previous-"))
    os.rename(out, backup / out.name)
    try:
        os.rename(tmp, out)
    except BaseException:
        os.rename(backup / out.name, out)
        backup.rmdir()
        raise
    shutil.rmtree(backup, ignore_errors=True)
