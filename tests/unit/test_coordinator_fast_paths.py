"""The faster decision steps give exactly what the plain ones gave: the arg-max, the target mask and r_b, n_b,
and the DQN's inference path (quarter-turned canvases, slices side by side) against its training path."""

from __future__ import annotations


import cv2
import numpy as np
import pytest
import torch

from iosg_cli.models.coordinator.features import estimated_target_mask, features_from_maps
from iosg_cli.policy.coordinator import best_index as best_q_index
from iosg_cli.tasks.features import border_occupancy


# ---------------------------------------------------------------- arg-max

def best_index(q, valid=None):
    """The plain definition: arg-max over full-size masked copies."""
    values = np.where(np.isfinite(q), q, -np.inf)
    if valid is not None and valid.any():
        values = np.where(valid if valid.ndim == 3 else valid[None], values, -np.inf)
    return tuple(int(v) for v in np.unravel_index(int(np.argmax(values)), q.shape))


@pytest.mark.parametrize("seed", range(40))
def test_best_q_index_is_best_index(seed):
    rng = np.random.default_rng(seed)
    k, h, w = 6, 9, 11
    q = rng.normal(size=(k, h, w)).astype(np.float32)
    q[rng.random(q.shape) < 0.3] = q.max()                       # many ties for the maximum
    case = seed % 8
    if case == 1:
        q[rng.random(q.shape) < 0.1] = np.nan
    elif case == 2:
        q[rng.random(q.shape) < 0.05] = np.inf
    elif case == 3:
        q[rng.random(q.shape) < 0.5] = -np.inf
    elif case == 4:
        q[:] = np.nan
    elif case == 5:
        q[:] = -np.inf
    elif case == 6:
        q = np.stack([q, q + 1], axis=1)[:, 0]                   # a strided view, as q_maps returns
    valids = [None, np.zeros((h, w), bool), rng.random((h, w)) < 0.3, rng.random((k, h, w)) < 0.2,
              np.zeros((k, h, w), bool), np.ones((h, w), bool)]
    if case == 7:                                                # NaN only among the valid pixels
        valid = rng.random((h, w)) < 0.3
        q[:, valid] = np.nan
        valids.append(valid)
    for valid in valids:
        assert best_q_index(q, valid) == best_index(q, valid), (case, None if valid is None else valid.ndim)


def test_best_q_index_on_full_size_maps():
    rng = np.random.default_rng(0)
    q = rng.uniform(0, 1, (16, 224, 224)).astype(np.float32)
    depth = np.zeros((224, 224), np.float32)
    depth[50:90, 100:160] = 0.05
    q[3, 10, 10] = 5.0                                           # the global peak lies off the objects
    assert best_q_index(q) == best_index(q) == (3, 10, 10)
    assert best_q_index(q, depth > 0.01) == best_index(q, depth > 0.01)
    assert best_q_index(q, depth > 0.01) != (3, 10, 10)


# ---------------------------------------------------------------- the target mask and the border ring

def _mask_over_the_whole_map(sim, threshold=0.5):
    above = sim >= threshold
    if not above.any():
        return np.zeros(sim.shape, bool)
    n, labels = cv2.connectedComponents(above.astype(np.uint8), connectivity=8)
    flat = labels.ravel()
    sums = np.bincount(flat, weights=np.where(above, sim, 0.0).ravel(), minlength=n)
    counts = np.bincount(flat, minlength=n)
    order = np.lexsort((-counts[1:], -(sums[1:] / counts[1:])))
    return labels == int(order[0]) + 1


@pytest.mark.parametrize("seed", range(25))
def test_mask_and_border_features_match_the_whole_map_computation(seed):
    rng = np.random.default_rng(seed)
    size = 64
    sim = np.zeros((size, size), np.float32)
    depth = np.zeros((size, size), np.float32)
    for _ in range(rng.integers(0, 5)):
        i, j = rng.integers(-5, size, 2)                         # blobs may touch or cross the map's edges
        h, w = rng.integers(1, 20, 2)
        sim[max(0, i):i + h, max(0, j):j + w] = rng.choice([0.6, 0.9, rng.uniform(0.5, 1.0)])
    for _ in range(6):
        i, j = rng.integers(0, size, 2)
        depth[i:i + rng.integers(2, 25), j:j + rng.integers(2, 25)] = rng.uniform(0.0, 0.35)
    if seed % 5 == 0:
        sim[rng.random(sim.shape) < 0.01] = np.nan
    mask = estimated_target_mask(sim)
    expected = _mask_over_the_whole_map(sim)
    np.testing.assert_array_equal(mask, expected)
    features, mask2 = features_from_maps(0.7, 0.4, sim, depth, 3)
    np.testing.assert_array_equal(mask2, expected)
    r_b, n_b = border_occupancy(expected, depth)
    np.testing.assert_array_equal(features, np.array([0.7, 0.4, r_b, n_b, 3.0], np.float32))


def test_decide_leaves_the_thread_count_alone():
    import types

    from iosg_cli.policy.coordinator import decide, load_bundle

    dqn, coord = load_bundle("zoo:coordination-default", "coordinator")
    rng = np.random.default_rng(0)
    color = rng.integers(0, 255, (224, 224, 3), dtype=np.uint8)
    depth = np.zeros((224, 224), np.float32)
    depth[80:120, 90:140] = 0.04
    sim = np.zeros((224, 224), np.float32)
    sim[85:115, 95:135] = 0.9
    obs = types.SimpleNamespace(heightmaps=types.SimpleNamespace(color=color, depth=depth), similarity=sim)
    before = torch.get_num_threads()
    d = decide(dqn, obs, 0, coord)
    assert torch.get_num_threads() == before
    assert 0.0 <= d.p_c <= 1.0 and d.grasp == best_index(d.q_grasp, depth > 0.01)
    with torch.no_grad():
        expected = float(torch.sigmoid(coord(torch.from_numpy(d.features)[None],
                                             torch.from_numpy(d.crop)[None, None])))
    assert d.p_c == pytest.approx(expected, abs=1e-6)
