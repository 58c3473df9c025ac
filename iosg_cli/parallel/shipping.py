"""Files that reach remote workers through Ray's object store, not through a shared disk.

The driver packs the files a run needs (scene files, the object folders they name, checkpoints) into
one archive (``Shipment``); each worker unpacks it once into a cache folder named by the archive's
hash and reads the files there (``FileView``). Files of installed packages (pybullet_data's meshes,
iosg's own textures and scenes) are not packed: every node has them, so their paths are rebased
onto the worker's own installation.
"""

from __future__ import annotations

import hashlib
import io
import os
import shutil
import tarfile
import tempfile
from dataclasses import dataclass
from pathlib import Path


def driver_path(p: str | None) -> str | None:
    """A path this process can see, made absolute (a worker has another working folder); names such as
    'zoo:NAME' and missing paths pass as they are."""
    return str(Path(p).resolve()) if p and Path(p).exists() else p


def installed_roots() -> dict[str, Path]:
    """Folders every node has as part of its installation, by a stable name."""
    import pybullet_data

    from iosg_cli.paths import PACKAGE
    from iosg_cli.scene.shipped import shipped_root
    from iosg_cli.zoo.registry import zoo_root

    return {"pybullet_data": Path(pybullet_data.getDataPath()).resolve(), "iosg_cli": PACKAGE.resolve(),
            "scenes": shipped_root().resolve(), "zoo": zoo_root().resolve()}


def _installed(path: Path, roots: dict[str, Path]) -> tuple[str, str] | None:
    for name, root in roots.items():
        if path == root or root in path.parents:
            return name, path.relative_to(root).as_posix()
    return None


@dataclass(frozen=True)
class Shipment:
    """A tar archive of files under their paths relative to ``root`` (the driver's common folder), and
    the driver's installed roots, so that paths into them can be rebased onto each worker's."""

    root: str
    data: bytes
    digest: str
    files: int
    installed: tuple = ()             # ((name, driver folder), ...)

    @classmethod
    def pack(cls, paths) -> "Shipment":
        """Pack files and folders (recursively); paths inside installed packages are left out."""
        roots = installed_roots()
        chosen: set[Path] = set()
        for p in paths:
            if p is None:
                continue
            p = Path(p).resolve()
            if _installed(p, roots) is not None:
                continue
            if p.is_dir():
                chosen.update(f for f in p.rglob("*") if f.is_file())
            elif p.is_file():
                chosen.add(p)
            else:
                from iosg_cli.errors import IosgError

                raise IosgError("file to send to the workers not found", source=str(p),
                                fix="check the path; every node reads the copy the driver sends")
        files = sorted(chosen)
        root = Path(os.path.commonpath([str(f.parent) for f in files])) if files else Path("/")
        buf = io.BytesIO()
        with tarfile.open(fileobj=buf, mode="w") as tar:
            for f in files:
                info = tar.gettarinfo(str(f), arcname=f.relative_to(root).as_posix())
                info.mtime, info.uid, info.gid, info.uname, info.gname = 0, 0, 0, "", ""
                with open(f, "rb") as handle:
                    tar.addfile(info, handle)
        data = buf.getvalue()
        return cls(str(root), data, hashlib.sha256(data).hexdigest(), len(files),
                   tuple((name, str(folder)) for name, folder in roots.items()))


def cache_folder() -> Path:
    """Where workers unpack shipments (``IOSG_SHIPMENT_CACHE``, default: the system's temporary folder)."""
    return Path(os.environ.get("IOSG_SHIPMENT_CACHE", Path(tempfile.gettempdir()) / "iosg-shipments"))


def unpack(shipment: Shipment) -> Path:
    """The folder holding ``shipment``'s files on this node, unpacked once (atomically) per archive."""
    target = cache_folder() / shipment.digest
    if target.is_dir():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{shipment.digest[:12]}-", dir=target.parent))
    try:
        with tarfile.open(fileobj=io.BytesIO(shipment.data), mode="r") as tar:
            tar.extractall(staging, filter="data")
        try:
            os.rename(staging, target)
        except OSError:                 # another worker on this node unpacked it first
            if not target.is_dir():
                raise
    finally:
        if staging.exists():
            shutil.rmtree(staging, ignore_errors=True)
    return target


class FileView:
    """Where a driver path's file lies on this worker: in the unpacked shipment, in the local
    installation, or (no shipment: the local back end) at the path itself."""

    def __init__(self, shipment: Shipment | None = None):
        self.shipment = shipment
        self.local_root = unpack(shipment) if shipment else None
        self.roots = installed_roots() if shipment else {}
        self.driver_roots = {name: Path(folder) for name, folder in shipment.installed} if shipment else {}

    def path(self, p: str | Path | None) -> str | None:
        """The local path of the driver's absolute path ``p``; ``None`` and names such as 'zoo:NAME' pass."""
        if p is None or self.shipment is None or not Path(p).is_absolute():
            return None if p is None else str(p)
        driver = Path(os.path.normpath(p))
        installed = _installed(driver, self.driver_roots)
        if installed is not None:
            name, rel = installed
            return str(self.roots[name] / rel)
        root = Path(self.shipment.root)
        if driver == root or root in driver.parents:
            return str(self.local_root / driver.relative_to(root))
        return str(p)
