"""Reading a generated matching dataset into memory for training and evaluation."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from iosg_cli.errors import IosgError
from iosg_cli.perception.crops import Crop


@dataclass
class ObjectCrops:
    id: str
    family: str
    split: str
    views: list[Crop]
    refs: list[Crop]


def load_index(data_dir: str | Path) -> dict:
    """The dataset's index.json as a dict."""
    path = Path(data_dir) / "index.json"
    if not path.is_file():
        raise IosgError("dataset index not found", source=str(path), fix="run 'iosg gen-data --out DIR' first")
    try:
        index = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise IosgError(f"index is not valid JSON ({exc})", source=str(path), fix="run 'iosg gen-data' again") from None
    if not isinstance(index, dict):
        raise IosgError(f"index is a JSON {type(index).__name__}, not an object", source=str(path),
                        fix="run 'iosg gen-data' again")
    return index


class EmptySplitError(IosgError):
    """The dataset has no usable object in the split asked for (a missing split, not a broken file)."""


ARRAYS = ("rgb", "depth", "mask")


def _unreadable(path: Path, problem: str) -> IosgError:
    return IosgError(f"object file is {problem}", source=str(path),
                     fix="delete this file and rerun 'iosg gen-data' with the same --out and options "
                         "(it resumes and makes only the missing files)")


def _crops(data, prefix: str, path: Path) -> list[Crop]:
    """The crops of ``prefix`` (views or refs): (N, s, s, 3) rgb, (N, s, s) depth and mask of one size."""
    rgb, depth, mask = (data[f"{prefix}_{name}"] for name in ARRAYS)
    n = len(rgb)
    if (rgb.ndim != 4 or rgb.shape[3] != 3 or depth.shape != rgb.shape[:3] or mask.shape != rgb.shape[:3]
            or n == 0):
        raise _unreadable(path, f"inconsistent: {prefix}_rgb {rgb.shape}, {prefix}_depth {depth.shape}, "
                                f"{prefix}_mask {mask.shape} (expected (N, s, s, 3), (N, s, s), (N, s, s))")
    depth = depth.astype(np.float32)
    return [Crop(rgb[k], depth[k], mask[k].astype(bool)) for k in range(n)]


def load_object(data_dir: Path, entry: dict, index_file: Path) -> ObjectCrops:
    """One object's views and references; a missing, truncated or corrupt file names itself and the fix."""
    try:
        path = data_dir / entry["file"]
        key = entry["id"], entry["family"], entry["split"]
    except (KeyError, TypeError) as exc:
        raise IosgError(f"object entry {entry!r} lacks {exc}", source=str(index_file), field="objects",
                        fix="run 'iosg gen-data' again to rewrite the index") from None
    if not path.is_file():
        raise _unreadable(path, "missing (listed in index.json)")
    try:
        with np.load(path, allow_pickle=False) as data:
            lacking = [f"{p}_{a}" for p in ("views", "refs") for a in ARRAYS if f"{p}_{a}" not in data.files]
            if lacking:
                raise _unreadable(path, f"incomplete: it lacks the array {', '.join(map(repr, lacking))}")
            return ObjectCrops(*key, _crops(data, "views", path), _crops(data, "refs", path))
    except IosgError:
        raise
    except Exception as exc:   # BadZipFile, zlib.error, EOFError, OSError, ValueError: all a damaged file
        raise _unreadable(path, f"truncated or corrupt ({type(exc).__name__}: {exc})") from None


def load_split(data_dir: str | Path, split: str) -> list[ObjectCrops]:
    """All objects of one split that have views and references."""
    data_dir = Path(data_dir)
    index_file = data_dir / "index.json"
    objects = load_index(data_dir).get("objects")
    if not isinstance(objects, list) or not all(isinstance(e, dict) for e in objects):
        raise IosgError("index has no list of objects", source=str(index_file), field="objects",
                        fix="run 'iosg gen-data' again to rewrite the index")
    out = [load_object(data_dir, e, index_file) for e in objects
           if e.get("split") == split and e.get("views") and e.get("refs")]
    if not out:
        splits = sorted({str(e.get("split")) for e in objects})
        raise EmptySplitError(f"split {split!r} is empty or missing", source=str(index_file),
                              fix=f"use one of: {', '.join(splits)}")
    return out


def load_split_selection(data_dir: str | Path, selection: str) -> list[ObjectCrops]:
    """``SPLIT`` or ``SPLIT:FAMILY``: the objects of a split, or of one family (or source prefix) within it."""
    split, _, family = selection.partition(":")
    objects = load_split(data_dir, split)
    if not family:
        return objects
    from iosg_cli.data.catalog import source_of

    kept = [o for o in objects if source_of(o.family, (family,))]
    if not kept:
        families = sorted({o.family for o in objects})
        raise EmptySplitError(f"split {split!r} has no object of family {family!r}",
                              source=str(Path(data_dir) / "index.json"),
                              fix=f"use one of: {', '.join(f'{split}:{f}' for f in families)}")
    return kept
