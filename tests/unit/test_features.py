import numpy as np
import pytest

from iosg_cli.tasks.features import (border_occupancy, border_ring, count_clusters, objects_on_top, path_crosses,
                                     visibility_threshold)
from iosg_cli.tasks.rewards import SceneFeatures, coordination_push_reward, explorer_reward, grasp_reward
from iosg_cli.types import Workspace


def square_mask(size=224, lo=100, hi=120):
    m = np.zeros((size, size), bool)
    m[lo:hi, lo:hi] = True
    return m


def test_border_ring_and_occupancy():
    mask = square_mask()
    ring = border_ring(mask, 10)
    assert not (ring & mask).any()
    assert ring[95, 110] and not ring[85, 110]
    depth = np.zeros(mask.shape, np.float32)
    assert border_occupancy(mask, depth) == (0.0, 0.0)
    depth[:, 121:] = 0.04          # an object along the right side of the target
    r_b, n_b = border_occupancy(mask, depth)
    occupied = (ring & (depth > 0.02)).sum()
    assert r_b == pytest.approx(occupied / ring.sum())
    assert n_b == pytest.approx(occupied / mask.sum())
    assert 0.15 < r_b < 0.35
    depth[:, 121:] = 0.5            # too tall to count (not an object on the table)
    assert border_occupancy(mask, depth)[0] == 0.0


def test_clusters():
    depth = np.zeros((224, 224), np.float32)
    depth[10:30, 10:30] = 0.04
    depth[10:30, 31:50] = 0.04      # touches the first across a 1 px gap: same cluster
    depth[150:170, 150:170] = 0.03
    assert count_clusters(depth) == 2


def test_objects_on_top_and_path():
    seg = np.full((50, 50), -1)
    seg[10:20, 10:20] = 7           # target visible part
    seg[20:30, 10:20] = 3           # object lying over the rest of the footprint
    footprint = np.zeros((50, 50), bool)
    footprint[10:30, 10:20] = True
    assert objects_on_top(seg, footprint, 7) == 1
    assert path_crosses(footprint, (40, 15), (25, 15))
    assert not path_crosses(footprint, (40, 40), (45, 45))


def test_rewards():
    before = SceneFeatures(visible_px=100, on_top=2, r_b=0.6, n_b=1.0, target_center=None)
    grown = SceneFeatures(visible_px=160, on_top=2, r_b=0.6, n_b=1.0, target_center=None)
    fewer = SceneFeatures(visible_px=110, on_top=1, r_b=0.45, n_b=1.0, target_center=None)
    assert explorer_reward(before, grown, False) == 0.5
    assert explorer_reward(before, before, True) == 0.5
    assert explorer_reward(before, fewer, False) == 0.25
    assert explorer_reward(before, before, False) == 0.0
    assert coordination_push_reward(before, fewer, False, True) == 0.5
    assert coordination_push_reward(before, before, True, True) == 0.25
    assert coordination_push_reward(before, before, True, False) == 0.0
    assert grasp_reward(True, False) == 1.0 and grasp_reward(False, True) == 0.5 and grasp_reward(False, False) == 0.0


def test_visibility_threshold_scales_with_resolution():
    assert visibility_threshold(Workspace()) == 200
    assert visibility_threshold(Workspace(resolution=0.004)) == 50
