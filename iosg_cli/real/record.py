"""The record of a ``run-real`` run: everything needed to look at it and to replay it offline.

Layout of ``--record DIR`` (each file written whole, ``steps.jsonl`` one line per motion, flushed as it goes,
so the record stays readable whatever stops the run)::

    run.json              settings, status (running | finished | failed | stopped | interrupted), outcome,
                          message, the last command sent
    calibration.yaml      the calibration used
    camera.json           the intrinsics used {width, height, fx, fy, cx, cy}
    reference.npz         the reference view: rgb (uint8), depth (float32), mask (bool); reference.png to look at
    frames/000000_rgb.png, frames/000000_depth.npy   every raw frame as captured (before depth repair)
    steps.jsonl           per motion: action, robot command, driver reply, decision, depth repair, timings
    maps/000000.npz       the maps each decision saw: color and depth heightmaps, similarity (S)
    step_00.png ...       the observation with the chosen action drawn (the last one without)
"""

from __future__ import annotations

import io
import json
import os
import time
from pathlib import Path

import numpy as np

from iosg_cli.errors import IosgError
from iosg_cli.fileio import atomic_write_bytes, atomic_write_json, atomic_write_text, json_text, write_png
from iosg_cli.types import ReferenceView

FORMAT = "iosg-run-real-record"
VERSION = 1


def npy_bytes(array: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, np.asarray(array), allow_pickle=False)
    return buf.getvalue()


def save_reference(path: Path, view: ReferenceView) -> None:
    buf = io.BytesIO()
    np.savez(buf, rgb=np.asarray(view.rgb, np.uint8), depth=np.asarray(view.depth, np.float32),
             mask=np.asarray(view.mask, bool))
    atomic_write_bytes(path, buf.getvalue())


def frame_paths(folder: Path, index: int) -> tuple[Path, Path]:
    return folder / "frames" / f"{index:06d}_rgb.png", folder / "frames" / f"{index:06d}_depth.npy"


def check_record_folder(folder: Path, option: str = "--record") -> Path:
    """A new or empty folder for a record (a record is never written over an earlier run's files)."""
    folder = Path(folder).expanduser()
    if folder.exists() and not folder.is_dir():
        raise IosgError(f"{folder} is a file, not a folder", source=option, fix="give a new folder for the record")
    if folder.is_dir() and any(folder.iterdir()):
        raise IosgError(f"{folder} is not empty", source=option,
                        fix="give a new folder: a record is never mixed with an earlier run's files")
    return folder


class RunRecorder:
    """Writes the record of one run as it happens."""

    def __init__(self, folder: Path, settings: dict):
        self.folder = check_record_folder(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        (self.folder / "frames").mkdir(exist_ok=True)
        self.settings = dict(settings)
        self.frames = 0
        self._steps = open(self.folder / "steps.jsonl", "a", encoding="utf-8")
        self.status("running")

    def status(self, status: str, **extra) -> None:
        atomic_write_json(self.folder / "run.json", {"format": FORMAT, "version": VERSION, "status": status,
                                                     "updated": time.time(), **self.settings, **extra})

    def calibration(self, text: str) -> None:
        atomic_write_text(self.folder / "calibration.yaml", text)

    def camera(self, intrinsics) -> None:
        atomic_write_json(self.folder / "camera.json", intrinsics.to_dict())

    def reference(self, view: ReferenceView, picture: np.ndarray | None = None) -> None:
        save_reference(self.folder / "reference.npz", view)
        write_png(self.folder / "reference.png", picture if picture is not None else view.rgb)

    def frame(self, rgb: np.ndarray, depth: np.ndarray) -> int:
        """Keep a raw frame; returns its index."""
        index = self.frames
        rgb_path, depth_path = frame_paths(self.folder, index)
        write_png(rgb_path, rgb)
        atomic_write_bytes(depth_path, npy_bytes(np.asarray(depth, np.float32)))
        self.frames += 1
        return index

    def step(self, record: dict) -> None:
        self._steps.write(json_text(record, compact=True))
        self._steps.flush()
        os.fsync(self._steps.fileno())

    def picture(self, step: int, image: np.ndarray) -> None:
        write_png(self.folder / f"step_{step:02d}.png", image)

    def maps(self, step: int, obs) -> None:
        """The maps the policy saw at a step: colour and depth heightmaps and S (when computed)."""
        arrays = {"color": obs.heightmaps.color, "depth": obs.heightmaps.depth}
        if obs.similarity is not None:
            arrays["similarity"] = np.asarray(obs.similarity, np.float32)
        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays)
        atomic_write_bytes(self.folder / "maps" / f"{step:06d}.npz", buf.getvalue())

    def close(self) -> None:
        if not self._steps.closed:
            self._steps.close()


def read_steps(folder: Path) -> list[dict]:
    """The motions of a record (a last line cut short by a crash is left out)."""
    path = Path(folder) / "steps.jsonl"
    if not path.is_file():
        raise IosgError("the record has no steps.jsonl", source=str(folder),
                        fix="give a folder written by 'iosg run-real --record'")
    steps = []
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            steps.append(json.loads(line))
        except json.JSONDecodeError:
            break
    return steps


__all__ = ["RunRecorder", "read_steps", "frame_paths", "check_record_folder", "save_reference", "FORMAT"]
