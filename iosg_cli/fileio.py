"""Atomic file writes: results appear whole or not at all."""

from __future__ import annotations

import errno
import json
import math
import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np


def _default_file_mode(path: Path) -> int:
    """The existing file's mode, else 0666 less the process umask."""
    if path.exists():
        return path.stat().st_mode & 0o7777
    return new_file_mode()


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


def new_file_mode() -> int:
    """The mode a plain open() gives a new file: 0666 less the umask."""
    return 0o666 & ~current_umask()


def new_folder_mode() -> int:
    """The mode a plain mkdir() gives a new folder: 0777 less the umask."""
    return 0o777 & ~current_umask()


def give_ordinary_modes(folder: Path) -> None:
    """Give ``folder`` and everything below it the modes of new files and folders (mkdtemp / safetensors: 0600)."""
    folder = Path(folder)
    os.chmod(folder, new_folder_mode())
    for item in folder.rglob("*"):
        if not item.is_symlink():
            os.chmod(item, new_folder_mode() if item.is_dir() else new_file_mode())


@contextmanager
def atomic_writer(path: str | Path):
    """A binary handle on a temporary file beside ``path``, renamed onto it (with a plain open()'s mode) on success."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = _temporary_beside(path, path.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            yield handle
        os.chmod(tmp, _default_file_mode(path))   # mkstemp makes 0600; give the mode a plain open() would
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file and a rename."""
    with atomic_writer(path) as handle:
        handle.write(data)
    return Path(path)


def atomic_write_text(path: str | Path, text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


def _json_default(value: Any):
    """What ``finite_json`` left that JSON cannot express (numpy values and paths are made plain there)."""
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def _json_default_as_text(value: Any):
    try:
        return _json_default(value)
    except TypeError:
        return f"<{type(value).__name__}: {value!r}>"


def finite_json(value: Any, _path: set | None = None) -> Any:
    """``value`` with every non-finite number (NaN, infinities; numpy's too) made None, numpy values and paths made
    plain; anything else is left for the encoder. A circular reference raises ValueError, as json's does."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, np.ndarray):
        return finite_json(value.tolist())
    if isinstance(value, np.generic):
        return finite_json(value.item())
    if isinstance(value, Path):
        return str(value)
    if not isinstance(value, (dict, list, tuple)):
        return value
    path = set() if _path is None else _path
    if id(value) in path:
        raise ValueError("Circular reference detected")
    path.add(id(value))
    try:
        if isinstance(value, dict):
            return {k: finite_json(v, path) for k, v in value.items()}
        return [finite_json(v, path) for v in value]
    finally:
        path.discard(id(value))


def json_text(payload: Any, unknown_as_text: bool = False, compact: bool = False) -> str:
    """``payload`` as indented JSON, or as one line with ``compact`` (numpy values and paths included).

    The text is strict JSON: a non-finite number (an undefined metric, NaN) is written as null, never as a bare
    NaN or Infinity. A value JSON cannot express raises TypeError (ValueError for a circular reference), or with
    ``unknown_as_text`` is written as the text ``<type: repr>``.
    """
    default = _json_default_as_text if unknown_as_text else _json_default
    if compact:
        return json.dumps(finite_json(payload), separators=(",", ":"), default=default, allow_nan=False) + "\n"
    return json.dumps(finite_json(payload), indent=2, default=default, allow_nan=False) + "\n"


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


def safe_file_name(text: str) -> str:
    """``text`` with every character but letters, digits, '-', '_' and '.' replaced by '_' (a file name)."""
    return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in text)


def read_marker(path: Path) -> dict | None:
    """The JSON object in a marker file a command left in its output folder; None if missing or unreadable."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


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
        raise _blocked(probe, parent, path, option)
    # a real probe, named like the write's temporary file (so a name too long shows): as root, os.access says
    # yes even for /proc
    fd, tmp = _temporary_beside(path, probe)
    os.close(fd)
    os.unlink(tmp)
    if path.exists() and not os.access(path, os.W_OK):
        raise IosgError(f"{path} is not writable", source=option, fix="choose a writable output file")


def _blocked(probe: Path, parent: Path, path: Path, option: str):
    """The error for a file standing where a folder of the output path must be."""
    from iosg_cli.errors import IosgError

    what = (f"{probe} is a file, not a folder, so {path.name} cannot be created in it" if probe == parent
            else f"{probe} is a file, so {parent} cannot be created")
    return IosgError(what, source=option, fix=f"choose a {option} path whose folders can be created "
                                              f"(not inside the file {probe.name})")


def check_output_dir(path: str | Path, option: str) -> Path:
    """Check, before any work starts, that ``path`` is or can become a folder this process can write in.

    Creates nothing (a temporary probe file is removed). Raises a clear error naming the option and the fix.
    """
    from iosg_cli.errors import IosgError

    path = Path(path).expanduser()
    if path.exists() and not path.is_dir():
        raise IosgError(f"{path} is a file, not a folder", source=option,
                        fix=f"give a folder path for {option} (a new folder, or one this command made)")
    probe = path.absolute()
    while not probe.exists() and not probe.is_symlink():
        probe = probe.parent
    if not probe.is_dir():
        raise _blocked(probe, path.absolute().parent, path, option)
    try:
        fd, tmp = tempfile.mkstemp(dir=probe, prefix=".iosg-probe-")
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        raise IosgError(f"cannot write in {probe} ({exc.strerror or exc})", source=option,
                        fix=f"choose a writable location for {option}") from None
    return path


def check_replaceable_folder(out: Path, force: bool, is_previous, replace_what: str, previous_name: str,
                             fix_new: str, detail: str = "", option: str = "--out") -> bool:
    """Refuse an output folder (``option``) a command may not write; True when it replaces its own earlier output.

    A new or empty folder is fine; a link or a file is refused; a non-empty folder needs ``force`` and
    ``is_previous(out)`` (made by the same command), since iosg never deletes what it did not write.
    """
    from iosg_cli.errors import IosgError

    if out.is_symlink():
        raise IosgError(f"{out} is a link", source=option, fix=fix_new)
    if not out.exists():
        check_output_dir(out, option)           # its folders can be made, and written in
        _probe_temporary_folder(out, option)
        return False
    if not out.is_dir():
        raise IosgError(f"{out} is a file, not a folder", source=option, fix=fix_new)
    check_output_dir(out.absolute().parent, option)   # the new folder is made beside it, then renamed
    _probe_temporary_folder(out, option)
    if not any(out.iterdir()):
        return False
    if not force:
        raise IosgError(f"{out} exists and is not empty", source=option,
                        fix=f"give a new folder, or add --force to replace a previous {replace_what}")
    if not is_previous(out):
        held = ", ".join(sorted(e.name for e in out.iterdir())[:5])
        raise IosgError(f"{out} is not a previous {previous_name} (it holds {held}){detail}", source=option,
                        fix=f"{fix_new}; iosg does not delete what it did not write")
    return True


def missing_folders(path: str | Path) -> list[Path]:
    """The folders above ``path`` that do not exist yet, deepest first (to remove them again after a failure)."""
    folders = []
    folder = Path(path).absolute().parent
    while not folder.exists() and not folder.is_symlink():
        folders.append(folder)
        folder = folder.parent
    return folders


def remove_empty_folders(folders: list[Path]) -> None:
    """Remove those of ``folders`` (deepest first) that exist and are empty; keep the rest."""
    for folder in sorted(folders, key=lambda f: len(f.parts), reverse=True):
        try:
            folder.rmdir()
        except OSError:
            pass


def discard_folder(tmp: Path, made: list[Path]) -> None:
    """Remove a temporary folder of our own and the (now empty) folders made for it."""
    shutil.rmtree(tmp, ignore_errors=True)
    remove_empty_folders(made)


def _probe_temporary_folder(out: Path, option: str) -> None:
    """Make and remove a folder named like the longest temporary folder beside ``out`` (a name too long shows now)."""
    from iosg_cli.errors import IosgError

    probe = out.absolute().parent
    while not probe.exists():
        probe = probe.parent
    try:
        Path(tempfile.mkdtemp(dir=probe, prefix=f".{out.name}.previous-")).rmdir()
    except OSError as exc:
        fix = (f"choose a shorter folder name for {option}" if exc.errno == errno.ENAMETOOLONG
               else f"choose a writable location for {option}")
        raise IosgError(f"cannot write {out} ({exc.strerror or exc})", source=option, fix=fix) from None


def new_folder_beside(out: Path, label: str) -> Path:
    """A new temporary folder of our own beside ``out`` (with a plain mkdir()'s mode, not mkdtemp's 0700)."""
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.{label}-"))
    os.chmod(tmp, new_folder_mode())
    return tmp


def move_folder_into_place(tmp: Path, out: Path, replace: bool) -> None:
    """Rename a finished folder to ``out``; a previous output there goes only once the new one is in place.

    The folder keeps the mode of the folder it replaces (or of an empty one standing there).
    """
    if out.is_dir():
        os.chmod(tmp, out.stat().st_mode & 0o7777)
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
