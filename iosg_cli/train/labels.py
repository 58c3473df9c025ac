"""Dense labels: simulated tries and demonstrations, stored by state, sampled with balanced outcomes.

Each training state whose motions were tried in the simulator (``tasks.tries``) is kept once, in
compact form (``replay.compact_state``); each try is an item pointing at its state: the action
(primitive, r, i, j), its reward label (the learning target: a try has no future value), whether it
held the target, and where it came from. The oracle's executed motions are items too, marked as
demonstrations, for the large-margin loss of DQfD (Hester et al. 2018).

States live in a ring of ``state_capacity`` slots; an item whose state slot was reused is dropped.
``sample`` draws a batch with each outcome group equally likely (grasp held the target / grasp failed /
push rewarded / push unrewarded), so rare successes are not drowned out; the tries of a scan (a lattice
of grasps over the target) stay out of it and come whole, state by state, from ``sample_scans``. ``save`` / ``load`` write one
.npz of plain arrays (no pickles) and restore it exactly.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from iosg_cli.errors import IosgError
from iosg_cli.fileio import atomic_writer

FORMAT_VERSION = 1
SOURCE_CODES = {"best": 0, "target": 1, "object": 2, "oracle": 3, "push": 4, "demo": 5, "executed": 6,
                "scan": 7}
STATE_PARTS = ("color", "depth", "similarity")
GROUPS = ("grasp-held", "grasp-failed", "push-rewarded", "push-unrewarded")


class LabelStore:
    """Labelled tries and demonstrations over a ring of compact states."""

    def __init__(self, state_capacity: int = 2000, item_capacity: int = 20000):
        if state_capacity < 1 or item_capacity < 1:
            raise ValueError("label store capacities must be positive")
        self.state_capacity, self.item_capacity = int(state_capacity), int(item_capacity)
        self.states_added = 0                 # states ever added (serial numbers)
        self.items_added = 0
        self._states: dict[str, np.ndarray] = {}
        self._serial = np.full(self.item_capacity, -1, np.int64)     # state serial of each item slot
        self._action = np.zeros((self.item_capacity, 4), np.int64)
        self._reward = np.zeros(self.item_capacity, np.float32)
        self._held = np.zeros(self.item_capacity, np.int8)
        self._source = np.zeros(self.item_capacity, np.int8)

    # ------------------------------------------------------------ adding
    def add_state(self, state: dict) -> int:
        """Keep one compact state; returns its serial number (items refer to it)."""
        if not self._states:
            for part in STATE_PARTS:
                a = np.asarray(state[part])
                self._states[part] = np.zeros((self.state_capacity, *a.shape), a.dtype)
        slot = self.states_added % self.state_capacity
        for part in STATE_PARTS:
            self._states[part][slot] = state[part]
        self.states_added += 1
        return self.states_added - 1

    def add(self, serial: int, action, reward: float, held_target: bool, source: str) -> None:
        """One labelled item of state ``serial``."""
        if source not in SOURCE_CODES:
            raise ValueError(f"unknown label source {source!r}")
        k = self.items_added % self.item_capacity
        self._serial[k] = int(serial)
        self._action[k] = np.asarray(action, np.int64)
        self._reward[k] = float(reward)
        self._held[k] = int(bool(held_target))
        self._source[k] = SOURCE_CODES[source]
        self.items_added += 1

    # ------------------------------------------------------------ reading
    def _live(self) -> np.ndarray:
        n = min(self.items_added, self.item_capacity)
        serial = self._serial[:n]
        alive = (serial >= 0) & (serial >= self.states_added - self.state_capacity)
        return np.nonzero(alive)[0]

    def __len__(self) -> int:
        return int(len(self._live()))

    def counts(self) -> dict:
        """Live items per outcome group and demonstrations."""
        live = self._live()
        groups = self._groups(live)
        scans = live[self._source[live] == SOURCE_CODES["scan"]]
        return {**{name: int(len(g)) for name, g in zip(GROUPS, groups)}, "demos": int(len(self._demos(live))),
                "scan_tries": int(len(scans)), "scan_held": int(self._held[scans].sum()),
                "scanned_states": int(len(np.unique(self._serial[scans])))}

    def _groups(self, live: np.ndarray) -> list[np.ndarray]:
        labelled = live[~np.isin(self._source[live], (SOURCE_CODES["demo"], SOURCE_CODES["scan"]))]
        grasp = self._action[labelled, 0] == 1
        held = self._held[labelled] == 1
        rewarded = self._reward[labelled] > 0
        return [labelled[grasp & held], labelled[grasp & ~held], labelled[~grasp & rewarded],
                labelled[~grasp & ~rewarded]]

    def _demos(self, live: np.ndarray) -> np.ndarray:
        return live[self._source[live] == SOURCE_CODES["demo"]]

    def state(self, serial: int) -> dict:
        slot = int(serial) % self.state_capacity
        return {part: self._states[part][slot] for part in STATE_PARTS}

    def item(self, k: int) -> dict:
        return {"state": self.state(self._serial[k]), "action": self._action[k].copy(),
                "reward": float(self._reward[k]), "held_target": bool(self._held[k])}

    def sample(self, n: int, rng: np.random.Generator, balance: bool = True) -> list[dict]:
        """``n`` labelled tries (not demonstrations): each outcome group equally likely when ``balance``."""
        live = self._live()
        groups = [g for g in self._groups(live) if len(g)]
        if not groups:
            return []
        if balance:
            picks = [groups[int(rng.integers(len(groups)))] for _ in range(n)]
            idx = [int(g[int(rng.integers(len(g)))]) for g in picks]
        else:
            pool = np.concatenate(groups)
            idx = [int(v) for v in pool[rng.integers(len(pool), size=n)]]
        return [self.item(k) for k in idx]

    def sample_scans(self, n: int, rng: np.random.Generator) -> list[dict]:
        """``n`` scanned states (with replacement), each with all its scan tries: {state, actions (m, 4),
        rewards (m,), held (m,) bool}; [] when no scan is live."""
        live = self._live()
        scans = live[self._source[live] == SOURCE_CODES["scan"]]
        if not len(scans):
            return []
        serials = np.unique(self._serial[scans])
        out = []
        for serial in serials[rng.integers(len(serials), size=n)]:
            idx = scans[self._serial[scans] == serial]
            out.append({"state": self.state(int(serial)), "actions": self._action[idx].copy(),
                        "rewards": self._reward[idx].copy(), "held": self._held[idx] == 1})
        return out

    def sample_demos(self, n: int, rng: np.random.Generator) -> list[dict]:
        demos = self._demos(self._live())
        if not len(demos):
            return []
        return [self.item(int(demos[int(rng.integers(len(demos)))])) for _ in range(n)]

    # ------------------------------------------------------------ persistence
    def save(self, path: str | Path) -> Path:
        path = Path(path)
        arrays = {"meta": np.array([FORMAT_VERSION, self.state_capacity, self.item_capacity, self.states_added,
                                    self.items_added], np.int64),
                  "serial": self._serial, "action": self._action, "reward": self._reward, "held": self._held,
                  "source": self._source}
        filled = min(self.states_added, self.state_capacity)      # only the slots in use
        for part, a in self._states.items():
            arrays[f"state_{part}"] = a[:filled]
        with atomic_writer(path) as handle:
            np.savez(handle, **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> "LabelStore":
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as data:
                meta = data["meta"]
                if int(meta[0]) != FORMAT_VERSION:
                    raise ValueError(f"format version {int(meta[0])}, expected {FORMAT_VERSION}")
                store = cls(int(meta[1]), int(meta[2]))
                store.states_added, store.items_added = int(meta[3]), int(meta[4])
                for name in ("serial", "action", "reward", "held", "source"):
                    value = data[name]
                    if value.shape != getattr(store, f"_{name}").shape:
                        raise ValueError(f"{name} has shape {value.shape}")
                    setattr(store, f"_{name}", value.astype(getattr(store, f"_{name}").dtype))
                filled = min(store.states_added, store.state_capacity)
                for part in STATE_PARTS:
                    if f"state_{part}" in data:
                        saved = data[f"state_{part}"]
                        if len(saved) != filled:
                            raise ValueError(f"state_{part} holds {len(saved)} states, expected {filled}")
                        store._states[part] = np.zeros((store.state_capacity, *saved.shape[1:]), saved.dtype)
                        store._states[part][:filled] = saved
        except FileNotFoundError:
            raise IosgError("the checkpoint's label store is missing", source=str(path),
                            fix="resume from another checkpoint, or train into a new --run folder") from None
        except (OSError, KeyError, ValueError, zipfile.BadZipFile, EOFError) as exc:
            raise IosgError(f"the label store is damaged ({exc})", source=str(path),
                            fix="resume from another checkpoint, or train into a new --run folder") from None
        return store
