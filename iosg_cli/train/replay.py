"""Prioritised experience replay (proportional, Schaul et al. 2016) with exact save / load.

A transition is a dict: ``state`` and ``next_state`` (each an array, e.g. the
(5, H, W) network input, or a dict of named arrays such as
:func:`compact_state` gives), ``action`` = (primitive 0 push / 1 grasp, r, i,
j), ``reward`` (float), ``done`` (bool), and optionally more numeric fields
(arrays or scalars, the same shape every time).

States are kept once per step: a transition whose ``state`` equals the
previous transition's ``next_state`` (the next step of the same episode)
shares its slot, so a chain of N steps stores N + 1 states, not 2 N. The slot
store is a ring of 2 x capacity entries, enough that a slot is only reused
once every transition referring to it has been evicted.

``save`` writes one .npz of plain numeric arrays (no pickles) holding the
contents, priorities, insertion position and maximum priority; ``load``
restores them so that sampling continues exactly as without the round trip.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from iosg_cli.errors import IosgError
from iosg_cli.fileio import atomic_writer

FORMAT_VERSION = 1
STATE_KEYS = ("state", "next_state")
REQUIRED_KEYS = ("state", "action", "reward", "next_state", "done")
_ARRAY_STATE = "array"         # part name used when states are plain arrays


def compact_state(color: np.ndarray, depth: np.ndarray, similarity: np.ndarray) -> dict:
    """Heightmaps stored compactly: colour uint8 (H, W, 3), depth float16 metres, similarity uint8 (S * 255).

    About 6 bytes a pixel (0.3 MB at 224 x 224) instead of 20 for the float32
    (5, H, W) input; :func:`expand_state` gives the heightmaps back.
    """
    sim = np.nan_to_num(np.asarray(similarity, np.float32), nan=0.0)
    depth = np.nan_to_num(np.asarray(depth, np.float32), nan=0.0, posinf=0.0, neginf=0.0)
    return {"color": np.ascontiguousarray(color, dtype=np.uint8),
            "depth": depth.astype(np.float16),
            "similarity": np.round(np.clip(sim, 0.0, 1.0) * 255.0).astype(np.uint8)}


def expand_state(parts: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(colour uint8, depth float32 metres, similarity float32 in [0, 1]) from :func:`compact_state`'s dict."""
    return (parts["color"], parts["depth"].astype(np.float32),
            parts["similarity"].astype(np.float32) / np.float32(255.0))


def _numeric(value, what: str) -> np.ndarray:
    a = np.asarray(value)
    if a.dtype.kind not in "biuf":
        raise ValueError(f"{what} must be numeric or boolean, got dtype {a.dtype}")
    return a


class PrioritizedReplay:
    """Proportional prioritised replay: P(i) ~ p_i ** alpha, p_i = |TD error| + eps; new ones get the maximum."""

    def __init__(self, capacity: int, alpha: float = 0.6, eps: float = 1e-3):
        if not isinstance(capacity, (int, np.integer)) or capacity < 1:
            raise ValueError(f"capacity must be a positive integer, got {capacity!r}")
        if alpha < 0 or eps <= 0:
            raise ValueError(f"alpha must be >= 0 and eps > 0, got alpha={alpha}, eps={eps}")
        self.capacity, self.alpha, self.eps = int(capacity), float(alpha), float(eps)
        self._size = 0                 # transitions held
        self._pos = 0                  # where the next transition goes
        self._allocated = 0            # state slots handed out so far (slot = count mod 2 * capacity)
        self._max_priority = 1.0
        self._priorities = np.zeros(self.capacity, np.float64)
        self._slots = np.full((self.capacity, 2), -1, np.int64)   # state / next_state slot of each transition
        self._last_next = -1           # next_state slot of the latest transition
        self._state_kind: str | None = None                       # "array" or "dict"
        self._states: dict[str, np.ndarray] = {}                  # part -> (2 * capacity, ...)
        self._fields: dict[str, np.ndarray] = {}                  # field -> (capacity, ...)

    def __len__(self) -> int:
        return self._size

    @property
    def position(self) -> int:
        """Index the next added transition will take."""
        return self._pos

    @property
    def max_priority(self) -> float:
        return self._max_priority

    @property
    def states_held(self) -> int:
        """Distinct states the held transitions refer to (N + 1 for one chained episode of N steps)."""
        return int(np.unique(self._slots[: self._size]).size)

    @property
    def priorities(self) -> np.ndarray:
        """Priorities p_i (|TD error| + eps) of the held transitions, a copy."""
        return self._priorities[: self._size].copy()

    # ------------------------------------------------------------ adding
    def _state_parts(self, state) -> tuple[str, dict[str, np.ndarray]]:
        if isinstance(state, dict):
            return "dict", {k: _numeric(v, f"state part {k!r}") for k, v in state.items()}
        return _ARRAY_STATE, {_ARRAY_STATE: _numeric(state, "state")}

    def _check_state(self, kind: str, parts: dict, layout: tuple[str, dict]) -> None:
        """Refuse a state unlike the layout (kind, part -> (shape, dtype)) of the first one."""
        ref_kind, ref = layout
        if kind != ref_kind or set(parts) != set(ref):
            what = "an array" if ref_kind == _ARRAY_STATE else f"a dict with parts {sorted(ref)}"
            raise ValueError(f"state must be {what} like the first one added")
        for k, v in parts.items():
            if (v.shape, v.dtype) != ref[k]:
                raise ValueError(f"state part {k!r} must have shape {ref[k][0]} and dtype {ref[k][1]}, "
                                 f"got {v.shape} {v.dtype}")

    def _same_as_slot(self, parts: dict, slot: int) -> bool:
        return all(np.array_equal(self._states[k][slot], v) for k, v in parts.items())

    def _store_state(self, parts: dict) -> int:
        slot = self._allocated % (2 * self.capacity)
        self._allocated += 1
        for k, v in parts.items():
            self._states[k][slot] = v
        return slot

    def add(self, transition: dict, priority: float | None = None) -> int:
        """Store a transition (its index is returned); ``priority`` is its |TD error| if known, else the maximum."""
        missing = [k for k in REQUIRED_KEYS if k not in transition]
        if missing:
            raise ValueError(f"transition lacks {', '.join(missing)}")
        kind, state = self._state_parts(transition["state"])
        next_kind, next_state = self._state_parts(transition["next_state"])
        layout = (self._state_kind, {k: (v.shape[1:], v.dtype) for k, v in self._states.items()}) \
            if self._state_kind else (kind, {k: (v.shape, v.dtype) for k, v in state.items()})
        self._check_state(kind, state, layout)
        self._check_state(next_kind, next_state, layout)
        values = {k: _numeric(v, k) for k, v in transition.items() if k not in STATE_KEYS}
        values["action"] = values["action"].astype(np.int64)
        values["reward"] = values["reward"].astype(np.float64)
        values["done"] = values["done"].astype(bool)
        if values["action"].shape != (4,):
            raise ValueError(f"action must be (primitive, r, i, j), got shape {values['action'].shape}")
        if self._fields:
            if set(values) != set(self._fields):
                raise ValueError(f"transition fields must be {sorted(self._fields)} like the first one, "
                                 f"got {sorted(values)}")
            for k, v in values.items():
                if v.shape != self._fields[k].shape[1:]:
                    raise ValueError(f"field {k!r} must have shape {self._fields[k].shape[1:]}, got {v.shape}")
        else:   # the first transition fixes the layout (zeros: memory is only committed as it is written)
            self._state_kind = kind
            self._states = {k: np.zeros((2 * self.capacity, *v.shape), v.dtype) for k, v in state.items()}
            self._fields = {k: np.zeros((self.capacity, *v.shape), v.dtype) for k, v in values.items()}
        # everything is checked: now write
        if self._last_next >= 0 and self._same_as_slot(state, self._last_next):
            state_slot = self._last_next
        else:
            state_slot = self._store_state(state)
        next_slot = self._store_state(next_state)
        idx = self._pos
        for k, v in values.items():
            self._fields[k][idx] = v
        self._slots[idx] = (state_slot, next_slot)
        self._last_next = next_slot
        p = self._max_priority if priority is None else abs(float(priority)) + self.eps
        self._priorities[idx] = p
        self._max_priority = max(self._max_priority, p)
        self._pos = (idx + 1) % self.capacity
        self._size = min(self._size + 1, self.capacity)
        return idx

    # ------------------------------------------------------------ sampling
    def _state(self, slot: int):
        if self._state_kind == _ARRAY_STATE:
            return self._states[_ARRAY_STATE][slot].copy()
        return {k: v[slot].copy() for k, v in self._states.items()}

    def get(self, index: int) -> dict:
        """Transition ``index`` as a dict (copies)."""
        if not 0 <= index < self._size:
            raise IndexError(f"index {index} outside the {self._size} transitions held")
        out = {k: (v[index].copy() if v.ndim > 1 else v[index].item()) for k, v in self._fields.items()}
        state_slot, next_slot = (int(s) for s in self._slots[index])
        out["state"], out["next_state"] = self._state(state_slot), self._state(next_slot)
        return out

    def sample(self, batch_size: int, rng: np.random.Generator, beta: float = 0.4):
        """(indices, transitions, importance weights) of ``batch_size`` draws with replacement, P(i) ~ p_i ** alpha.

        Weights are (N P(i)) ** -beta divided by the largest possible weight
        (that of the least likely transition), so they lie in (0, 1].
        """
        if self._size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        p = self._priorities[: self._size] ** self.alpha
        cdf = np.cumsum(p)
        total = cdf[-1]
        idx = np.minimum(np.searchsorted(cdf, rng.random(batch_size) * total, side="right"), self._size - 1)
        probs = p[idx] / total
        weights = (self._size * probs) ** (-beta) / (self._size * p.min() / total) ** (-beta)
        return idx.astype(np.int64), [self.get(int(i)) for i in idx], weights.astype(np.float32)

    def update_priorities(self, indices, td_errors) -> None:
        """Set p_i = |TD error| + eps for the sampled indices."""
        indices = np.asarray(indices, np.int64).reshape(-1)
        p = np.abs(np.asarray(td_errors, np.float64).reshape(-1)) + self.eps
        if indices.shape != p.shape:
            raise ValueError(f"{indices.shape[0]} indices but {p.shape[0]} TD errors")
        if indices.size and (indices.min() < 0 or indices.max() >= self._size):
            raise IndexError(f"indices must lie in [0, {self._size})")
        self._priorities[indices] = p
        if p.size:
            self._max_priority = max(self._max_priority, float(p.max()))

    # ------------------------------------------------------------ persistence
    def save(self, path: str | Path) -> Path:
        """Write the whole buffer to one .npz (atomically: a temporary file beside it, then a rename)."""
        path = Path(path)
        used = np.unique(self._slots[: self._size].reshape(-1)) if self._size else np.zeros(0, np.int64)
        arrays = {
            "meta": np.array([FORMAT_VERSION, self.capacity, self._size, self._pos, self._allocated,
                              self._last_next, {None: -1, _ARRAY_STATE: 0, "dict": 1}[self._state_kind]], np.int64),
            "params": np.array([self.alpha, self.eps, self._max_priority], np.float64),
            "priorities": self._priorities[: self._size],
            "slots": self._slots[: self._size],
            "used_slots": used,
        }
        for k, v in self._fields.items():
            arrays[f"field.{k}"] = v[: self._size]
        for k, v in self._states.items():
            arrays[f"state.{k}"] = v[used]
        with atomic_writer(path) as handle:         # a plain open()'s mode, not mkstemp's 0600
            np.savez(handle, **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> "PrioritizedReplay":
        """Restore a buffer written by :meth:`save` (contents, priorities, position); refuses anything else."""
        path = Path(path)
        fix = "resume from a checkpoint whose replay.npz is intact, or start a new run"
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {k: data[k] for k in data.files}
        except FileNotFoundError:
            raise IosgError("replay buffer file not found", source=str(path), fix=fix) from None
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
            raise IosgError(f"replay buffer is not a readable .npz ({exc})", source=str(path), fix=fix) from None
        try:
            return cls._from_arrays(arrays)
        except (KeyError, ValueError, IndexError) as exc:
            raise IosgError(f"replay buffer is inconsistent ({exc})", source=str(path), fix=fix) from None

    @classmethod
    def _from_arrays(cls, a: dict) -> "PrioritizedReplay":
        meta, params = a["meta"], a["params"]
        if meta.shape != (7,) or params.shape != (3,):
            raise ValueError("meta / params have the wrong shape")
        version, capacity, size, pos, allocated, last_next, kind = (int(v) for v in meta)
        if version != FORMAT_VERSION:
            raise ValueError(f"format version {version}, expected {FORMAT_VERSION}")
        buf = cls(capacity, float(params[0]), float(params[1]))
        buf._max_priority = float(params[2])
        if not (0 <= size <= capacity and 0 <= pos < capacity and allocated >= 0 and -1 <= last_next < 2 * capacity):
            raise ValueError("size, position or slot counters out of range")
        buf._size, buf._pos, buf._allocated, buf._last_next = size, pos, allocated, last_next
        buf._state_kind = {-1: None, 0: _ARRAY_STATE, 1: "dict"}[kind]
        if a["priorities"].shape != (size,) or a["slots"].shape != (size, 2):
            raise ValueError("priorities / slots do not match the size")
        buf._priorities[:size] = a["priorities"]
        buf._slots[:size] = a["slots"]
        used = a["used_slots"]
        if size and (used.min() < 0 or used.max() >= 2 * capacity or not np.isin(a["slots"], used).all()):
            raise ValueError("state slots out of range")
        for key, v in a.items():
            if key.startswith("field."):
                if v.shape[0] != size:
                    raise ValueError(f"{key} holds {v.shape[0]} rows, expected {size}")
                store = np.zeros((capacity, *v.shape[1:]), v.dtype)
                store[:size] = v
                buf._fields[key[len("field."):]] = store
            elif key.startswith("state."):
                if v.shape[0] != used.shape[0]:
                    raise ValueError(f"{key} holds {v.shape[0]} states, expected {used.shape[0]}")
                store = np.zeros((2 * capacity, *v.shape[1:]), v.dtype)
                store[used] = v
                buf._states[key[len("state."):]] = store
        if size and (not set(REQUIRED_KEYS) - set(STATE_KEYS) <= set(buf._fields) or not buf._states):
            raise ValueError("required fields are missing")
        return buf
