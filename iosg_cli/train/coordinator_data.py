"""Recorded coordinator data: one sample per executed grasp, written as RUN/coordinator/part-<iteration>.npz.

Each part holds ``features`` float32 (N, 5) = (q_g, q_p, r_b, n_b, c_g),
``crops`` float16 (N, S, S) = m_t, ``labels`` uint8 (N,) (1 = target grasped) and
``iteration`` int64 (N,). A part is named by the last iteration it holds and is
never overwritten. The training run flushes at each of its checkpoints, before
writing the checkpoint (samples still pending when a checkpoint is in place would
be lost on resume); a run
resumed from the checkpoint at iteration T opens the recorder with
``resume_iteration=T``, which drops the samples recorded after T (they are
recorded again by the resumed run), so a resumed run records what an
uninterrupted one does.
"""

from __future__ import annotations

import io
import re
import zipfile
import zlib
from pathlib import Path

import numpy as np

from iosg_cli.errors import IosgError
from iosg_cli.fileio import atomic_write_bytes

FOLDER = "coordinator"
PART = re.compile(r"^part-(\d{8})\.npz$")
KEYS = ("features", "crops", "labels", "iteration")
N_FEATURES = 5


NOT_A_RUN_PART = ("move this part file out of the folder (the other parts still load); part files come from "
                  "'iosg train-dqn --run RUN', which writes them into RUN/coordinator")


def part_name(iteration: int) -> str:
    return f"part-{int(iteration):08d}.npz"


def part_files(folder: Path) -> list[tuple[int, Path]]:
    """(last iteration, path) of the part files in ``folder``, in order."""
    if not folder.is_dir():
        return []
    found = [(int(m.group(1)), p) for p in folder.iterdir() if (m := PART.match(p.name)) and p.is_file()]
    return sorted(found)


def data_folder(path: str | Path) -> Path:
    """RUN (holding coordinator/) or the coordinator folder itself; a clear error when it is missing."""
    path = Path(path)
    if not path.exists():
        raise IosgError("the data folder does not exist", source=str(path),
                        fix="give a training run folder (RUN, holding coordinator/part-*.npz) or its coordinator/ folder")
    if not path.is_dir():
        raise IosgError("the data path is a file, not a folder", source=str(path),
                        fix="give a training run folder (RUN, holding coordinator/part-*.npz) or its coordinator/ folder")
    return path / FOLDER if (path / FOLDER).is_dir() else path


def _fail(path: Path, message: str, fix: str | None = None) -> IosgError:
    return IosgError(message, source=str(path), fix=fix or "move this part file out of the folder (or restore it "
                                                              "from a backup); the other parts still load")


def read_part(path: Path) -> dict[str, np.ndarray]:
    """One part file, checked: all four arrays, matching lengths, the documented shapes, finite values."""
    try:
        with np.load(path, allow_pickle=False) as npz:
            missing = [k for k in KEYS if k not in npz.files]
            if missing:
                raise _fail(path, f"the part file lacks the array(s) {', '.join(missing)}")
            arrays = {k: npz[k] for k in KEYS}
    except IosgError:
        raise
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError, KeyError) as exc:
        raise _fail(path, f"the part file is truncated or corrupt ({type(exc).__name__}: {exc})") from None
    f, c, y, it = (arrays[k] for k in KEYS)
    n = f.shape[0] if f.ndim >= 1 else -1
    if f.ndim != 2 or f.shape[1] != N_FEATURES or not np.issubdtype(f.dtype, np.floating):
        raise IosgError(f"features must be float (N, {N_FEATURES}), got {f.dtype} {f.shape}", source=str(path),
                        field="features", fix=NOT_A_RUN_PART)
    if c.ndim != 3 or c.shape[0] != n or c.shape[1] != c.shape[2] or not np.issubdtype(c.dtype, np.floating):
        raise IosgError(f"crops must be float (N, S, S) with N = {n}, got {c.dtype} {c.shape}", source=str(path),
                        field="crops", fix=NOT_A_RUN_PART)
    for key, arr in (("labels", y), ("iteration", it)):
        if arr.shape != (n,) or not (np.issubdtype(arr.dtype, np.integer) or arr.dtype == bool):
            raise IosgError(f"{key} must be integer (N,) with N = {n}, got {arr.dtype} {arr.shape}",
                            source=str(path), field=key, fix=NOT_A_RUN_PART)
    if not np.isin(y, (0, 1)).all():
        raise IosgError("labels must be 0 or 1", source=str(path), field="labels",
                        fix=NOT_A_RUN_PART)
    for key, arr in (("features", f), ("crops", c)):
        if not np.isfinite(arr).all():
            raise IosgError(f"{key} hold NaN or infinite values", source=str(path), field=key,
                            fix="move this part file out of the folder; the other parts still load")
    return {"features": f.astype(np.float32), "crops": c.astype(np.float16), "labels": y.astype(np.uint8),
            "iteration": it.astype(np.int64)}


def load_samples(path: str | Path, up_to_iteration: int | None = None) -> dict[str, np.ndarray]:
    """All recorded samples of a run (iteration <= ``up_to_iteration`` when given), parts in order."""
    folder = data_folder(path)
    parts = part_files(folder)
    if not parts:
        raise IosgError("no recorded coordinator samples (no part-*.npz files)", source=str(folder),
                        fix="give the folder of a training run that executed grasps (RUN or RUN/coordinator)")
    chunks, size, previous = [], None, None
    for _, file in parts:
        part = read_part(file)
        if previous is not None and len(part["iteration"]) and part["iteration"].min() <= previous[1]:
            raise IosgError(f"its samples start at iteration {part['iteration'].min()}, not after those of "
                            f"{previous[0].name} (up to {previous[1]})", source=str(file), field="iteration",
                            fix="the two parts overlap: keep the run's own parts only (resume the run to repair "
                                "an interrupted cut)")
        if len(part["iteration"]):
            previous = (file, int(part["iteration"].max()))
        if size is not None and part["crops"].shape[1] != size and len(part["labels"]):
            raise IosgError(f"crops are {part['crops'].shape[1]} px here but {size} px in earlier parts",
                            source=str(file), field="crops", fix="keep one crop size per run")
        if len(part["labels"]):
            size = part["crops"].shape[1]
        if up_to_iteration is not None:
            keep = part["iteration"] <= up_to_iteration
            part = {k: v[keep] for k, v in part.items()}
        chunks.append(part)
    chunks = [c for c in chunks if len(c["labels"])]
    if not chunks:
        limit = f" up to iteration {up_to_iteration}" if up_to_iteration is not None else ""
        raise IosgError(f"the part files hold no samples{limit}", source=str(folder),
                        fix="record grasps first, or raise the iteration limit")
    return {k: np.concatenate([c[k] for c in chunks]) for k in KEYS}


def _npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return buf.getvalue()


class CoordinatorRecorder:
    """Collects (features, m_t, label, iteration) per executed grasp; ``flush`` writes a new part file.

    ``resume_iteration``: the iteration of the checkpoint a resumed run starts from;
    parts written after it by the interrupted run are removed (or cut back to it).
    """

    def __init__(self, run_dir: str | Path, resume_iteration: int | None = None):
        self.folder = Path(run_dir) / FOLDER
        self._features: list[np.ndarray] = []
        self._crops: list[np.ndarray] = []
        self._labels: list[int] = []
        self._iterations: list[int] = []
        if resume_iteration is not None:
            self._discard_after(int(resume_iteration))
        parts = part_files(self.folder)
        self.last_flushed = parts[-1][0] if parts else -1

    def _discard_after(self, iteration: int) -> None:
        for last, file in part_files(self.folder):
            if last <= iteration:
                continue
            part = read_part(file)
            keep = part["iteration"] <= iteration
            if keep.any():                  # a part reaching past the checkpoint: keep its earlier samples
                kept = {k: v[keep] for k, v in part.items()}
                target = self.folder / part_name(int(kept["iteration"].max()))
                if not target.exists():
                    atomic_write_bytes(target, _npz_bytes(kept))
                elif not all(np.array_equal(v, read_part(target)[k]) for k, v in kept.items()):
                    raise _fail(file, f"cannot cut the part back to iteration {iteration}: {target.name} exists",
                                fix="move one of the two part files out of the folder")
                # (an equal target: a cut interrupted before the original went; finish it)
            file.unlink()

    def __len__(self) -> int:
        return len(self._labels)

    def add(self, features, crop, label, iteration: int) -> None:
        """One executed grasp: features (5,), crop (S, S) in metres, label 1 if the target was grasped."""
        f = np.asarray(features, dtype=np.float32).reshape(-1)
        c = np.asarray(crop, dtype=np.float32)
        if f.shape != (N_FEATURES,) or not np.isfinite(f).all():
            raise ValueError(f"features must be {N_FEATURES} finite numbers, got {features!r}")
        if c.ndim != 2 or c.shape[0] != c.shape[1] or not np.isfinite(c).all():
            raise ValueError(f"crop must be a finite square (S, S) array, got shape {c.shape}")
        if self._crops and c.shape != self._crops[0].shape:
            raise ValueError(f"crop shape {c.shape} differs from the earlier {self._crops[0].shape}")
        if int(label) not in (0, 1) or float(label) != int(label):
            raise ValueError(f"label must be 0 or 1, got {label!r}")
        iteration = int(iteration)
        floor = self._iterations[-1] if self._iterations else self.last_flushed + 1
        if iteration < floor:
            raise ValueError(f"iteration {iteration} is before the recorded ones (next allowed: {floor}); "
                             f"a resumed run passes resume_iteration")
        self._features.append(f)
        self._crops.append(c.astype(np.float16))
        self._labels.append(int(label))
        self._iterations.append(iteration)

    def flush(self) -> Path | None:
        """Write the pending samples as part-<last iteration>.npz (atomically); None when nothing is pending."""
        if not self._labels:
            return None
        last = self._iterations[-1]
        path = self.folder / part_name(last)
        if path.exists():
            raise _fail(path, "a part file for this iteration already exists (parts are never overwritten)",
                        fix=f"move it out of {self.folder} and rerun 'iosg train-dqn --run {self.folder.parent}' "
                            f"(a resumed run records the grasps after its checkpoint again)")
        atomic_write_bytes(path, _npz_bytes({
            "features": np.stack(self._features), "crops": np.stack(self._crops),
            "labels": np.asarray(self._labels, np.uint8), "iteration": np.asarray(self._iterations, np.int64)}))
        self._features, self._crops, self._labels, self._iterations = [], [], [], []
        self.last_flushed = last
        return path
