"""Prioritised replay: contents, shared states, priorities, and exact save / load (real files)."""

from __future__ import annotations

import numpy as np
import pytest

from iosg_cli.errors import IosgError
from iosg_cli.train.replay import PrioritizedReplay, compact_state, expand_state


def _state(seed: int, size: int = 8) -> dict:
    rng = np.random.default_rng(seed)
    return compact_state(rng.integers(0, 256, (size, size, 3), dtype=np.uint8),
                         rng.uniform(0, 0.3, (size, size)).astype(np.float32),
                         rng.uniform(0, 1, (size, size)).astype(np.float32))


def _transition(k: int, state_seed: int, next_seed: int, done: bool = False) -> dict:
    return {"state": _state(state_seed), "next_state": _state(next_seed),
            "action": np.array([k % 2, k % 16, k % 8, (3 * k) % 8]), "reward": 0.25 * (k % 5),
            "done": done, "motions": np.int64(k)}


def _episodes(n: int, rng: np.random.Generator) -> list[dict]:
    """n transitions in episodes of random length: within one, each state is the previous next state."""
    out, seed, k = [], 1000, 0
    while len(out) < n:
        steps = int(rng.integers(1, 5))
        for s in range(steps):
            out.append(_transition(k, seed + s, seed + s + 1, done=s == steps - 1))
            k += 1
        seed += 100
    return out[:n]


def _equal(a: dict, b: dict) -> bool:
    if set(a) != set(b):
        return False
    for key in a:
        x, y = a[key], b[key]
        if isinstance(x, dict):
            if set(x) != set(y) or not all(np.array_equal(x[p], y[p]) and x[p].dtype == y[p].dtype for p in x):
                return False
        elif not np.array_equal(np.asarray(x), np.asarray(y)):
            return False
    return True


def test_holds_the_latest_transitions_in_a_ring_with_shared_states():
    rng = np.random.default_rng(0)
    added = _episodes(53, rng)
    buf = PrioritizedReplay(capacity=7)
    for t in added:
        idx = buf.add(t)
    assert len(buf) == 7 and idx == (53 - 1) % 7 and buf.position == 53 % 7
    for i in range(7):                       # every held transition is intact after many evictions
        k = 53 - 7 + ((i - 53) % 7)
        assert _equal(buf.get(i), added[k]), f"slot {i} (transition {k})"
    with pytest.raises(IndexError):
        buf.get(7)


def test_a_chained_episode_stores_each_state_once():
    buf = PrioritizedReplay(capacity=10)
    for k in range(5):
        buf.add(_transition(k, k, k + 1))
    assert buf.states_held == 6
    buf.add(_transition(5, 50, 51))          # a new episode: its first state is new
    assert buf.states_held == 8


def test_compact_state_round_trip_is_close():
    rng = np.random.default_rng(1)
    color = rng.integers(0, 256, (5, 6, 3), dtype=np.uint8)
    depth = rng.uniform(0, 0.3, (5, 6)).astype(np.float32)
    sim = rng.uniform(0, 1, (5, 6)).astype(np.float32)
    parts = compact_state(color, depth, sim)
    assert sum(p.nbytes for p in parts.values()) == 5 * 6 * 6
    c, d, s = expand_state(parts)
    assert np.array_equal(c, color)
    np.testing.assert_allclose(d, depth, atol=2e-4)
    np.testing.assert_allclose(s, sim, atol=0.5 / 255 + 1e-6)


def test_save_load_restores_everything_and_sampling_continues_identically(tmp_path):
    rng = np.random.default_rng(2)
    added = _episodes(40, rng)
    buf = PrioritizedReplay(capacity=16, alpha=0.7, eps=0.01)
    for t in added[:30]:
        buf.add(t)
    idx, _, _ = buf.sample(8, np.random.default_rng(3))
    buf.update_priorities(idx, np.linspace(-2.0, 3.0, 8))
    path = buf.save(tmp_path / "replay.npz")
    assert path.is_file() and not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
    loaded = PrioritizedReplay.load(path)
    assert (len(loaded), loaded.position, loaded.max_priority) == (len(buf), buf.position, buf.max_priority)
    assert (loaded.capacity, loaded.alpha, loaded.eps) == (16, 0.7, 0.01)
    assert np.array_equal(loaded.priorities, buf.priorities)
    assert all(_equal(loaded.get(i), buf.get(i)) for i in range(len(buf)))
    # the same rng state samples the same; adding more (wrapping the ring) keeps both in step
    results = []
    for replay in (buf, loaded):
        for t in added[30:]:
            replay.add(t)
        results.append(replay.sample(6, np.random.default_rng(4)))
    (i1, t1, w1), (i2, t2, w2) = results
    assert np.array_equal(i1, i2) and np.array_equal(w1, w2)
    assert all(_equal(a, b) for a, b in zip(t1, t2))
    assert all(_equal(loaded.get(i), buf.get(i)) for i in range(len(buf)))


def test_plain_array_states_and_an_empty_buffer_round_trip(tmp_path):
    empty = PrioritizedReplay(capacity=3)
    assert len(PrioritizedReplay.load(empty.save(tmp_path / "empty.npz"))) == 0
    buf = PrioritizedReplay(capacity=3)
    x = np.arange(2 * 4 * 4, dtype=np.float32).reshape(2, 4, 4)
    buf.add({"state": x, "next_state": x + 1, "action": [0, 1, 2, 3], "reward": 1.0, "done": True})
    back = PrioritizedReplay.load(buf.save(tmp_path / "r.npz")).get(0)
    assert np.array_equal(back["state"], x) and np.array_equal(back["next_state"], x + 1)
    assert back["done"] is True and back["reward"] == 1.0 and back["action"].tolist() == [0, 1, 2, 3]


def test_priorities_set_the_sampling_frequency_and_the_importance_weights():
    buf = PrioritizedReplay(capacity=4, alpha=0.6, eps=1e-3)
    for k in range(3):
        buf.add(_transition(k, 10 * k, 10 * k + 1))
    assert np.array_equal(buf.priorities, np.ones(3))          # new ones get the maximum priority
    buf.update_priorities([0, 1, 2], [2.0, 0.5, 0.0])
    p = (np.array([2.0, 0.5, 0.0]) + 1e-3) ** 0.6
    expected = p / p.sum()
    idx, _, weights = buf.sample(20000, np.random.default_rng(0), beta=0.4)
    freq = np.bincount(idx, minlength=3) / idx.size
    np.testing.assert_allclose(freq, expected, atol=0.01)      # binomial sd < 0.004
    w_of = {int(i): float(w) for i, w in zip(idx, weights)}
    assert w_of[2] == pytest.approx(1.0)                       # the least likely has the largest weight
    assert w_of[0] == pytest.approx((expected[0] / expected[2]) ** -0.4, rel=1e-5)
    buf.add(_transition(3, 30, 31))                             # the new maximum is 2.001
    assert buf.priorities[3] == pytest.approx(2.001)
    buf.add(_transition(4, 40, 41), priority=0.1)
    assert buf.priorities[0] == pytest.approx(0.101)            # ring wrapped onto index 0


def test_bad_transitions_are_refused_without_changing_the_buffer():
    buf = PrioritizedReplay(capacity=4)
    buf.add(_transition(0, 0, 1))
    bad = _transition(1, 1, 2)
    del bad["reward"]
    with pytest.raises(ValueError, match="reward"):
        buf.add(bad)
    wrong = _transition(1, 1, 2)
    wrong["next_state"] = _state(3, size=9)
    with pytest.raises(ValueError, match="shape"):
        buf.add(wrong)
    with pytest.raises(ValueError, match="action"):
        buf.add({**_transition(1, 1, 2), "action": np.array([0, 1, 2])})
    assert len(buf) == 1 and buf.position == 1 and buf.states_held == 2
    with pytest.raises(ValueError, match="empty"):
        PrioritizedReplay(capacity=2).sample(1, np.random.default_rng(0))


def test_unreadable_or_pickled_files_are_refused(tmp_path):
    with pytest.raises(IosgError, match="not found"):
        PrioritizedReplay.load(tmp_path / "missing.npz")
    buf = PrioritizedReplay(capacity=4)
    buf.add(_transition(0, 0, 1))
    data = buf.save(tmp_path / "r.npz").read_bytes()
    (tmp_path / "cut.npz").write_bytes(data[: len(data) // 2])
    with pytest.raises(IosgError, match="replay"):
        PrioritizedReplay.load(tmp_path / "cut.npz")
    np.savez(tmp_path / "pickled.npz", meta=np.array([{"a": 1}], dtype=object))
    with pytest.raises(IosgError, match="not a readable"):
        PrioritizedReplay.load(tmp_path / "pickled.npz")
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(IosgError, match="inconsistent"):
        PrioritizedReplay.load(tmp_path / "other.npz")
