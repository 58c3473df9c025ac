"""The resolution ceiling of scanned grasp outcomes: shares of holding grasps around each try."""

import numpy as np
import pytest

from iosg_cli.evaluation.grasp_scan import expected_top1, local_rate_ceiling, neighbourhood_rates


def _lattice(rows, cols, angles):
    return np.array([(r, i, j) for r in range(angles) for i in rows for j in cols], np.int64)


def test_isolated_holding_grasps_are_found_exactly_but_lost_to_a_coarse_neighbourhood():
    a = _lattice(range(0, 20, 4), range(0, 20, 4), 8)
    held = (a[:, 0] == 3) & (a[:, 1] == 8) & np.isin(a[:, 2], (4, 12))     # two lone grasps, one jaw angle
    assert local_rate_ceiling([(a, held)], 0, 0, 8)["top1_success"] == 1.0
    # within 4 px, the grasp between them sees both hold (2 of 5) and each of them only itself (1 of 5)
    rates = neighbourhood_rates(a, held, 4, 0, 8)
    between = (a[:, 0] == 3) & (a[:, 1] == 8) & (a[:, 2] == 8)
    assert rates[between][0] == pytest.approx(2 / 5) and rates[held].max() == pytest.approx(1 / 5)
    assert local_rate_ceiling([(a, held)], 4, 0, 8)["top1_success"] == 0.0


def test_a_strip_at_one_jaw_angle_is_diluted_by_a_rotation_tolerance():
    a = _lattice(range(0, 20, 4), range(0, 20, 4), 8)
    held = (a[:, 0] == 3) & (a[:, 2] == 8)            # one column of the lattice, one jaw angle
    assert local_rate_ceiling([(a, held)], 4, 0, 8)["top1_success"] == 1.0     # the strip's middle leads
    # one angle either way: the strip's middle ties at angles 2, 3 and 4, and only angle 3 holds
    assert local_rate_ceiling([(a, held)], 4, 1, 8)["top1_success"] == pytest.approx(1 / 3)


def test_a_wide_holding_region_survives_a_coarse_neighbourhood():
    a = _lattice(range(0, 40, 4), range(0, 40, 4), 4)
    held = a[:, 2] < 20                                 # the left half holds at every angle
    assert local_rate_ceiling([(a, held)], 8, 1, 4)["top1_success"] == 1.0


def test_angles_wrap_and_states_without_a_hold_are_left_out():
    a = np.array([[0, 0, 0], [3, 0, 0], [1, 0, 0]])
    held = np.array([True, True, False])
    assert neighbourhood_rates(a, held, 0, 1, 4)[0] == pytest.approx(2 / 3)      # r 0 and r 3 are neighbours
    out = local_rate_ceiling([(a, held), (a, np.zeros(3, bool))], 0, 0, 4)
    assert out["graspable_states"] == 1
    assert expected_top1(np.array([1.0, 1.0, 0.0]), np.array([True, False, True])) == 0.5
    with pytest.raises(ValueError):
        neighbourhood_rates(a, held[:2], 0, 0, 4)
