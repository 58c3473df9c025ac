"""Depth frames with missing values: small holes filled, large ones refused with a message."""

from __future__ import annotations

import numpy as np
import pytest

from iosg_cli.real.depth import repair_depth
from iosg_cli.real.drivers import CameraError


def _ramp():
    return np.tile(np.linspace(0.70, 0.80, 200, dtype=np.float32), (150, 1))


def test_small_holes_are_filled_from_their_neighbours():
    depth = _ramp()
    holes = depth.copy()
    holes[50:54, 100:104] = np.nan
    holes[10, 10] = 0.0
    holes[120:122, 30:33] = np.inf
    out, report = repair_depth(holes, max_hole_area=0.01, max_invalid=0.3)
    assert np.isfinite(out).all() and (out > 0).all()
    valid = np.isfinite(holes) & (holes > 0)
    np.testing.assert_array_equal(out[valid], depth[valid])                  # measured pixels untouched
    assert np.abs(out[50:54, 100:104] - depth[50:54, 100:104]).max() < 0.003
    assert report.holes == 3 and report.filled_pixels == 16 + 1 + 6


def test_a_large_hole_refuses_the_frame_and_says_where():
    depth = _ramp()
    depth[20:60, 20:80] = 0.0                      # 8 % of the image
    with pytest.raises(CameraError) as err:
        repair_depth(depth, max_hole_area=0.01, max_invalid=0.3, source="camera realsense")
    text = str(err.value)
    assert "hole of 8.0 %" in text and "x 20..80" in text and "max_hole_area" in text
    assert err.value.source == "camera realsense"


def test_a_large_hole_outside_the_region_is_filled():
    depth = _ramp()
    depth[:, :30] = np.nan                         # the left band a RealSense leaves, outside the workspace
    region = np.zeros(depth.shape, bool)
    region[:, 60:] = True
    out, _ = repair_depth(depth, max_hole_area=0.01, max_invalid=0.3, region=region)
    assert np.isfinite(out).all()


@pytest.mark.parametrize("fill, words", [(np.nan, "no valid pixel"), (0.0, "no valid pixel")])
def test_empty_frames(fill, words):
    with pytest.raises(CameraError, match=words):
        repair_depth(np.full((40, 40), fill, np.float32), 0.01, 0.3)


def test_too_much_missing_depth_and_wrong_shapes():
    depth = _ramp()
    depth[::2] = np.nan                            # 50 % missing in thin stripes
    with pytest.raises(CameraError, match="50.0 % of the depth frame is missing"):
        repair_depth(depth, 0.01, 0.3)
    with pytest.raises(CameraError, match="shape"):
        repair_depth(np.zeros((4, 4, 3), np.float32), 0.01, 0.3)
    region = np.ones((150, 200), bool)
    some = _ramp()
    some[::10] = np.nan                            # 10 % missing, all inside the workspace
    with pytest.raises(CameraError, match="sees the workspace"):
        repair_depth(some, 0.01, 0.3, region=region, max_region_invalid=0.05)
