"""The prioritised replay as a Ray actor of its own, for ``train-dqn --actors N --backend ray``.

Actors send their transitions (with initial priorities) straight to the replay actor, staged under
(episode, motion); the learner commits them in its own order, one motion at a time, so the buffer
grows exactly as it does in the learner's process with the local back end, and it samples with the
learner's random generator (its state travels with each call). A retried actor stages the same
transitions again under the same keys; staged transitions the learner never took are dropped at the
next round.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from iosg_cli.train.replay import PrioritizedReplay


def _to_bytes(replay: PrioritizedReplay) -> bytes:
    with tempfile.TemporaryDirectory() as tmp:
        path = replay.save(Path(tmp) / "replay.npz")
        return path.read_bytes()


def _from_bytes(data: bytes) -> PrioritizedReplay:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "replay.npz"
        path.write_bytes(data)
        return PrioritizedReplay.load(path)


class ReplayHost:
    """A ``PrioritizedReplay`` with a staging area for actors' transitions."""

    def __init__(self, data: bytes):
        self.replay = _from_bytes(data)
        self.staged: dict = {}

    def stage(self, key, transitions) -> None:
        self.staged[tuple(key)] = transitions

    def commit(self, key) -> None:
        for transition, priority in self.staged.pop(tuple(key)):
            self.replay.add(transition, priority)

    def drop_staged(self) -> None:
        self.staged.clear()

    def add(self, transition, priority) -> None:
        self.replay.add(transition, priority)

    def size(self) -> int:
        return len(self.replay)

    def sample(self, batch_size: int, rng_state: dict, beta: float):
        rng = np.random.default_rng()
        rng.bit_generator.state = rng_state
        idx, batch, weights = self.replay.sample(batch_size, rng, beta=beta)
        return idx, batch, weights, rng.bit_generator.state

    def update_priorities(self, indices, td_errors) -> None:
        self.replay.update_priorities(indices, td_errors)

    def to_bytes(self) -> bytes:
        return _to_bytes(self.replay)


class RemoteReplay:
    """The learner's handle on a ``ReplayHost`` actor, with the ``PrioritizedReplay`` methods it uses."""

    def __init__(self, replay: PrioritizedReplay):
        import ray

        self._ray = ray
        self.handle = ray.remote(num_cpus=0)(ReplayHost).remote(_to_bytes(replay))

    def _get(self, ref):
        return self._ray.get(ref)

    def stage(self, key, transitions) -> None:
        self._get(self.handle.stage.remote(key, transitions))

    def commit(self, key) -> None:
        self._get(self.handle.commit.remote(key))

    def drop_staged(self) -> None:
        self._get(self.handle.drop_staged.remote())

    def add(self, transition: dict, priority: float | None = None) -> None:
        self._get(self.handle.add.remote(transition, priority))

    def __len__(self) -> int:
        return self._get(self.handle.size.remote())

    def sample(self, batch_size: int, rng: np.random.Generator, beta: float = 0.4):
        idx, batch, weights, state = self._get(self.handle.sample.remote(batch_size, rng.bit_generator.state, beta))
        rng.bit_generator.state = state
        return np.array(idx), batch, np.array(weights)      # writable copies of what Ray hands over

    def update_priorities(self, indices, td_errors) -> None:
        self._get(self.handle.update_priorities.remote(np.asarray(indices), np.asarray(td_errors)))

    def save(self, path) -> Path:
        from iosg_cli.fileio import atomic_write_bytes

        atomic_write_bytes(path, self._get(self.handle.to_bytes.remote()))
        return Path(path)

    def local(self) -> PrioritizedReplay:
        """The buffer as it is now, in this process."""
        return _from_bytes(self._get(self.handle.to_bytes.remote()))

    def close(self) -> None:
        self._ray.kill(self.handle)
