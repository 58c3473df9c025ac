"""Per-step pictures: camera image, heightmaps with the chosen action drawn, reference.

``iosg eval --record DIR`` writes ``DIR/<scene>/trial_NNN/step_NN.png`` and ``DIR/iosg-record.json`` (what
made it). The pictures go to a new folder beside ``DIR`` that is renamed into place when the run ends, so
the record holds one run's pictures, whole; an interrupted run leaves none.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from iosg_cli.fileio import atomic_write_json, check_replaceable_folder, is_within, read_marker, write_png

RECORD_MARKER = "iosg-record.json"
TRIAL = re.compile(r"^trial_\d{3,}$")
STEP = re.compile(r"^step_\d{2,}\.png$")
from iosg_cli.types import Action, Observation, Primitive


def depth_colormap(depth: np.ndarray, max_height: float = 0.15) -> np.ndarray:
    import cv2

    scaled = np.clip(depth / max_height, 0, 1)
    img = cv2.applyColorMap((scaled * 255).astype(np.uint8), cv2.COLORMAP_VIRIDIS)
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def similarity_colormap(values: np.ndarray) -> np.ndarray:
    import cv2

    img = cv2.applyColorMap((np.clip(values, 0, 1) * 255).astype(np.uint8), cv2.COLORMAP_INFERNO)
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def similarity_tiles(result, obs: Observation) -> list[tuple[str, np.ndarray]]:
    """Tiles for a similarity result: S on the camera image and S as a heightmap."""
    return [("S (camera)", similarity_colormap(result.image)), ("S heightmap", similarity_colormap(result.heightmap))]


def draw_action(image: np.ndarray, action: Action, push_length_px: float) -> np.ndarray:
    """Draw a push arrow or a grasp jaw line on a heightmap-sized image."""
    import cv2

    out = image.copy()
    c = (int(action.j), int(action.i))
    dx, dy = math.cos(action.theta), math.sin(action.theta)
    if action.primitive == Primitive.PUSH:
        end = (int(round(c[0] + dx * push_length_px)), int(round(c[1] + dy * push_length_px)))
        cv2.arrowedLine(out, c, end, (255, 255, 255), 2, tipLength=0.25)
        cv2.circle(out, c, 4, (255, 80, 80), -1)
    else:
        half = 20
        p0 = (int(round(c[0] - dx * half)), int(round(c[1] - dy * half)))
        p1 = (int(round(c[0] + dx * half)), int(round(c[1] + dy * half)))
        cv2.line(out, p0, p1, (255, 255, 255), 2)
        cv2.circle(out, c, 4, (80, 255, 80), -1)
    return out


def _fit(img: np.ndarray, height: int) -> np.ndarray:
    import cv2

    if img.ndim == 2:
        img = np.repeat(img[..., None], 3, axis=2)
    scale = height / img.shape[0]
    return cv2.resize(img, (max(1, int(round(img.shape[1] * scale))), height), interpolation=cv2.INTER_NEAREST)


def _label(img: np.ndarray, text: str) -> np.ndarray:
    import cv2

    out = img.copy()
    cv2.putText(out, text, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    return out


def panel(obs: Observation, action: Action | None = None, push_length: float = 0.10,
          extra: list[tuple[str, np.ndarray]] | None = None, height: int = 280) -> np.ndarray:
    """Side-by-side picture of one observation (and action, if any)."""
    hm_color = obs.heightmaps.color
    hm_depth = depth_colormap(obs.heightmaps.depth)
    if action is not None:
        n = push_length / obs.workspace.resolution
        hm_color = draw_action(hm_color, action, n)
        hm_depth = draw_action(hm_depth, action, n)
    tiles = [("camera", obs.rgb), ("colour heightmap", hm_color), ("depth heightmap", hm_depth)]
    if obs.similarity is not None and not extra:
        tiles.append(("S heightmap", similarity_colormap(obs.similarity)))
    if extra:
        tiles.extend(extra)
    if obs.reference is not None:
        tiles.append(("reference", obs.reference))
    row = [_label(_fit(img, height), name) for name, img in tiles]
    gap = np.full((height, 4, 3), 255, dtype=np.uint8)
    parts = []
    for k, tile in enumerate(row):
        parts.append(tile)
        if k < len(row) - 1:
            parts.append(gap)
    return np.concatenate(parts, axis=1)


def write_step(folder: Path, step: int, obs: Observation, action: Action | None, push_length: float) -> Path:
    return write_png(Path(folder) / f"step_{step:02d}.png", panel(obs, action, push_length))


def _only_steps(trial: Path) -> bool:
    return (trial.is_dir() and not trial.is_symlink() and TRIAL.match(trial.name) is not None
            and all(STEP.match(f.name) and f.is_file() and not f.is_symlink() for f in trial.iterdir()))


def is_previous_record(folder: Path) -> bool:
    """True for a folder ``iosg eval --record`` wrote: its marker, and scene folders of trial_NNN/step_NN.png only."""
    if (read_marker(folder / RECORD_MARKER) or {}).get("command") != "eval":
        return False
    for scene in folder.iterdir():
        if scene.name == RECORD_MARKER:
            continue
        if not scene.is_dir() or scene.is_symlink() or not all(_only_steps(t) for t in scene.iterdir()):
            return False
    return True


def check_record_folder(record: Path, force: bool, out: Path) -> bool:
    """Refuse a ``--record`` folder eval may not write; True when it replaces an earlier eval record."""
    from iosg_cli.errors import IosgError

    if is_within(out.expanduser().resolve(), record.expanduser().resolve()):
        raise IosgError(f"the report {out} would lie inside the record folder {record}", source="--out",
                        fix="write the report outside the --record folder")
    return check_replaceable_folder(record, force, is_previous_record, "eval record", "eval record",
                                    "give a new (or empty) folder for the step pictures", option="--record",
                                    detail=f"; --force only replaces a folder holding {RECORD_MARKER} and "
                                           "<scene>/trial_NNN/step_NN.png pictures")


def write_record_marker(folder: Path, report: dict) -> Path:
    """``folder/iosg-record.json``: the command, policy and seed that made the pictures, and the scenes."""
    return atomic_write_json(Path(folder) / RECORD_MARKER, {
        "command": "eval", "policy": report["policy"], "seed": report["seed"],
        "trials_per_case": report["trials_per_case"], "scenes": [c["scene"] for c in report["cases"]]})
