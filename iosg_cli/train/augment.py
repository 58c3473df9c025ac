"""Augmentation of labelled heightmap states: rotations in 360/K-degree steps and small translations.

A state is the compact dict of ``replay.compact_state`` (colour, depth, similarity heightmaps); an
action is (primitive, r, i, j). Rotating the heightmaps by phi = k * 2 pi / K about the map centre
turns a motion at (r, i, j) into one at (r + k, i', j') with (j', i') the pixel rotated the same way
(x grows with the column, y with the row: DESIGN.md), so the label carries over unchanged. A pixel
that leaves the map drops the sample (``None``). Pure numpy / OpenCV.
"""

from __future__ import annotations

import math

import numpy as np


def rotation_matrix(k: int, num_rotations: int, height: int, width: int) -> np.ndarray:
    """The 2 x 3 forward map (col, row) -> (col', row') of a rotation by k * 2 pi / K about the map centre."""
    phi = 2.0 * math.pi * k / num_rotations
    c, s = math.cos(phi), math.sin(phi)
    cx, cy = (width - 1) / 2.0, (height - 1) / 2.0
    rot = np.array([[c, -s], [s, c]])
    return np.hstack([rot, (np.array([cx, cy]) - rot @ np.array([cx, cy]))[:, None]])


def rotate_state(state: dict, action, k: int, num_rotations: int):
    """(state, action) rotated by k rotation steps, or None when the action's pixel leaves the map."""
    import cv2

    grasp, r, i, j = (int(v) for v in action)
    h, w = state["depth"].shape
    m = rotation_matrix(k, num_rotations, h, w)
    jj, ii = m @ np.array([j, i, 1.0])
    i2, j2 = int(round(ii)), int(round(jj))
    if not (0 <= i2 < h and 0 <= j2 < w):
        return None
    flags_lin = cv2.INTER_LINEAR
    flags_near = cv2.INTER_NEAREST
    out = {"color": cv2.warpAffine(state["color"], m, (w, h), flags=flags_lin, borderMode=cv2.BORDER_CONSTANT,
                                   borderValue=0),
           "depth": cv2.warpAffine(state["depth"].astype(np.float32), m, (w, h), flags=flags_near,
                                   borderMode=cv2.BORDER_CONSTANT, borderValue=0).astype(state["depth"].dtype),
           "similarity": cv2.warpAffine(state["similarity"], m, (w, h), flags=flags_near,
                                        borderMode=cv2.BORDER_CONSTANT, borderValue=0)}
    return out, np.array([grasp, (r + k) % num_rotations, i2, j2], np.int64)


def shift_state(state: dict, action, di: int, dj: int):
    """(state, action) translated by (di, dj) pixels (emptied borders are table), or None if the pixel leaves."""
    grasp, r, i, j = (int(v) for v in action)
    h, w = state["depth"].shape
    i2, j2 = i + di, j + dj
    if not (0 <= i2 < h and 0 <= j2 < w):
        return None

    def move(a):
        out = np.zeros_like(a)
        src_r = slice(max(0, -di), min(h, h - di))
        dst_r = slice(max(0, di), min(h, h + di))
        src_c = slice(max(0, -dj), min(w, w - dj))
        dst_c = slice(max(0, dj), min(w, w + dj))
        out[dst_r, dst_c] = a[src_r, src_c]
        return out

    return {key: move(value) for key, value in state.items()}, np.array([grasp, r, i2, j2], np.int64)


def augment(state: dict, action, rng: np.random.Generator, num_rotations: int, rotations: bool = True,
            shift_px: int = 0):
    """A random rotation (k in [0, K)) and translation (|d| <= shift_px) of one sample; the sample itself
    when the drawn transform would move its pixel off the map."""
    out = (state, np.asarray(action, np.int64))
    if rotations:
        k = int(rng.integers(num_rotations))
        if k:
            out = rotate_state(out[0], out[1], k, num_rotations) or out
    if shift_px > 0:
        di, dj = (int(v) for v in rng.integers(-shift_px, shift_px + 1, size=2))
        if di or dj:
            out = shift_state(out[0], out[1], di, dj) or out
    return out
