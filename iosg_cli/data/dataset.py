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
    path = Path(data_dir) / "index.json"
    if not path.is_file():
        raise IosgError("dataset index not found", source=str(path), fix="run 'iosg gen-data --out DIR' first")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise IosgError(f"index is not valid JSON ({exc})", source=str(path), fix="run 'iosg gen-data' again") from None


def _crops(data, prefix: str) -> list[Crop]:
    rgb, depth, mask = data[f"{prefix}_rgb"], data[f"{prefix}_depth"].astype(np.float32), data[f"{prefix}_mask"]
    return [Crop(rgb[k], depth[k], mask[k]) for k in range(len(rgb))]


def load_split(data_dir: str | Path, split: str) -> list[ObjectCrops]:
    """All objects of one split that have views and references."""
    data_dir = Path(data_dir)
    index = load_index(data_dir)
    out = []
    for e in index["objects"]:
        if e["split"] != split or not e.get("views") or not e.get("refs"):
            continue
        with np.load(data_dir / e["file"]) as data:
            out.append(ObjectCrops(e["id"], e["family"], e["split"], _crops(data, "views"), _crops(data, "refs")))
    if not out:
        splits = sorted({e["split"] for e in index["objects"]})
        raise IosgError(f"split {split!r} is empty or missing", source=str(data_dir / "index.json"),
                        fix=f"use one of: {', '.join(splits)}")
    return out
