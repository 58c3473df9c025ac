"""Finding a checkpoint folder for ``--model``: a local path, or ``zoo:NAME``.

For ``zoo:NAME``: the shipped folder first, then the Hugging Face cache, then a
download with ``huggingface_hub``. ``HF_ENDPOINT``, ``HF_HOME`` /
``HF_HUB_CACHE``, ``HF_HUB_OFFLINE`` and ``HF_TOKEN`` are read when the call
is made. Every file's sha256 is checked after a download and before a load;
a mismatch keeps nothing that was not there before and explains.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Callable

from iosg_cli.errors import IosgError
from iosg_cli.zoo.registry import ZooEntry, get_entry

ZOO_PREFIX = "zoo:"


def sha256_file(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def hub_cache_dir() -> Path:
    if os.environ.get("HF_HUB_CACHE"):
        return Path(os.environ["HF_HUB_CACHE"])
    home = os.environ.get("HF_HOME") or os.path.join(os.path.expanduser("~"), ".cache", "huggingface")
    return Path(home) / "hub"


def offline() -> bool:
    return os.environ.get("HF_HUB_OFFLINE", "").strip().lower() in ("1", "true", "yes", "on")


def _hub_filename(entry: ZooEntry, path: str) -> str:
    return f"{entry.hub.subfolder.strip('/')}/{path}" if entry.hub and entry.hub.subfolder else path


def _restore_fix(entry: ZooEntry, where: str) -> str:
    """How to get a good copy back: a shipped file comes with iosg, a cached one from the hub."""
    if where == "shipped":
        return "restore the file (reinstall iosg to restore a shipped checkpoint)"
    return f"restore the file, or run 'iosg zoo pull {entry.name}' to fetch a good copy"


def check_hashes(entry: ZooEntry, files: dict[str, Path], where: str) -> None:
    """Raise a clear error unless every file's sha256 is the registry's."""
    for f in entry.files:
        try:
            actual = sha256_file(files[f.path])
        except OSError as exc:
            raise IosgError(f"cannot read {f.path} ({where}: {exc.strerror or exc})", source=str(files[f.path]),
                            fix=_restore_fix(entry, where)) from None
        if actual != f.sha256:
            raise IosgError(f"sha256 of {f.path} is {actual[:16]}..., the registry says {f.sha256[:16]}... "
                            f"({where}); the file was changed or corrupted, so it is not loaded",
                            source=str(files[f.path]), fix=_restore_fix(entry, where))


def shipped_files(entry: ZooEntry) -> dict[str, Path] | None:
    if entry.shipped is None:
        return None
    files = {f.path: entry.shipped / f.path for f in entry.files}
    return files if all(p.is_file() for p in files.values()) else None


def cached_files(entry: ZooEntry, revision: str | None = None) -> dict[str, Path] | None:
    """The entry's files in the hub cache at ``revision``, if all are there (no network)."""
    from huggingface_hub import try_to_load_from_cache

    if entry.hub is None:
        return None
    rev = revision or entry.hub.revision
    out = {}
    for f in entry.files:
        hit = try_to_load_from_cache(entry.hub.repo_id, _hub_filename(entry, f.path), cache_dir=str(hub_cache_dir()),
                                     revision=rev)
        if not isinstance(hit, str):
            return None
        out[f.path] = Path(hit)
    return out


def download(entry: ZooEntry, revision: str | None = None,
             progress: Callable[[str], None] | None = None) -> dict[str, Path]:
    """Download the entry's files into the hub cache, checking each sha256."""
    from huggingface_hub import hf_hub_download

    if entry.hub is None:
        if shipped_files(entry) is not None:
            raise IosgError(f"{entry.name} is shipped with iosg and has no hub copy, so there is no revision "
                            f"{revision!r} to download", source="--revision",
                            fix="leave --revision out: 'iosg zoo verify' checks the shipped files")
        missing = [f.path for f in entry.files if entry.shipped is None or not (entry.shipped / f.path).is_file()]
        raise IosgError(f"{entry.name} is not on the hub and its shipped files are missing "
                        f"({', '.join(missing)} in {entry.shipped})",
                        fix="reinstall iosg to restore the shipped checkpoint")
    if offline():
        raise IosgError(f"HF_HUB_OFFLINE is set and {entry.name} is not in the cache ({hub_cache_dir()})",
                        fix=f"run 'iosg zoo pull {entry.name}' once while online (or unset HF_HUB_OFFLINE)")
    rev = revision or entry.hub.revision
    endpoint = os.environ.get("HF_ENDPOINT") or None
    out = {}
    for f in entry.files:
        name = _hub_filename(entry, f.path)
        before = cached_files(entry, rev)
        had = before is not None and f.path in before
        try:
            path = Path(hf_hub_download(entry.hub.repo_id, name, revision=rev, cache_dir=str(hub_cache_dir()),
                                        endpoint=endpoint, token=os.environ.get("HF_TOKEN") or None))
        except IosgError:
            raise
        except Exception as exc:   # huggingface_hub / httpx raise many kinds
            status = getattr(getattr(exc, "response", None), "status_code", None)
            what = f"HTTP {status}" if status else type(exc).__name__
            raise IosgError(f"could not download {name} of {entry.hub.repo_id}@{rev} from "
                            f"{endpoint or 'the Hugging Face hub'} ({what}: {str(exc).splitlines()[0][:200]})",
                            fix="check the repo id, revision and HF_ENDPOINT / network, then run "
                                f"'iosg zoo pull {entry.name}' again") from None
        actual = sha256_file(path)
        if actual != f.sha256:
            if not had:                       # keep the cache clean: drop what this download added
                blob = Path(os.path.realpath(path))
                for p in (path, blob):
                    try:
                        p.unlink()
                    except FileNotFoundError:
                        pass
            raise IosgError(f"downloaded {name} has sha256 {actual[:16]}..., the registry says {f.sha256[:16]}...; "
                            "it was refused and not kept", source=f"{endpoint or 'hub'}/{entry.hub.repo_id}@{rev}",
                            fix="the server sent other bytes than were published: check HF_ENDPOINT, or update "
                                "the registry if the checkpoint was re-published")
        out[f.path] = path
        if progress:
            progress(f.path)
    return out


def entry_files(entry: ZooEntry, revision: str | None = None,
                progress: Callable[[str], None] | None = None) -> tuple[dict[str, Path], str]:
    """(files, where) for an entry: shipped, cached or downloaded; hashes checked."""
    files = shipped_files(entry) if revision is None else None
    where = "shipped"
    if files is None:
        files, where = cached_files(entry, revision), "hub cache"
    if files is None:
        files, where = download(entry, revision, progress), "downloaded"
    check_hashes(entry, files, where)
    return files, where


def entry_folder(entry: ZooEntry, files: dict[str, Path]) -> Path:
    """The one folder that holds every file at its registry path (``dqn/config.json`` lies in ``FOLDER/dqn/``)."""
    roots = set()
    for rel, path in files.items():
        root = Path(path)
        for _ in Path(rel).parts:
            root = root.parent
        roots.add(root)
    if len(roots) != 1:
        raise IosgError(f"{entry.name}'s files are not in one folder", fix="list files of one checkpoint folder")
    return roots.pop()


def resolve_model(spec: str | Path, revision: str | None = None) -> Path:
    """A checkpoint folder (a bundle folder for kind ``bundle``) for a local path or ``zoo:NAME``."""
    text = str(spec)
    if not text.startswith(ZOO_PREFIX):
        return Path(text)
    entry = get_entry(text[len(ZOO_PREFIX):])
    files, _ = entry_files(entry, revision)
    return entry_folder(entry, files)
