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


def _rotate_maps(state: dict, m: np.ndarray) -> dict:
    import cv2

    h, w = state["depth"].shape
    border = {"borderMode": cv2.BORDER_CONSTANT, "borderValue": 0}
    return {"color": cv2.warpAffine(state["color"], m, (w, h), flags=cv2.INTER_LINEAR, **border),
            "depth": cv2.warpAffine(state["depth"].astype(np.float32), m, (w, h), flags=cv2.INTER_NEAREST,
                                    **border).astype(state["depth"].dtype),
            "similarity": cv2.warpAffine(state["similarity"], m, (w, h), flags=cv2.INTER_NEAREST, **border)}


def _shift_maps(state: dict, di: int, dj: int) -> dict:
    h, w = state["depth"].shape

    def move(a):
        out = np.zeros_like(a)
        src_r = slice(max(0, -di), min(h, h - di))
        dst_r = slice(max(0, di), min(h, h + di))
        src_c = slice(max(0, -dj), min(w, w - dj))
        dst_c = slice(max(0, dj), min(w, w + dj))
        out[dst_r, dst_c] = a[src_r, src_c]
        return out

    return {key: move(value) for key, value in state.items()}


def _rotate_actions(actions: np.ndarray, k: int, num_rotations: int, height: int, width: int) -> np.ndarray:
    """Actions (n, 4) with their pixels rotated by k steps about the map centre and r shifted by k."""
    m = rotation_matrix(k, num_rotations, height, width)
    a = np.array(actions, np.int64).reshape(-1, 4)
    jj, ii = m @ np.stack([a[:, 3], a[:, 2], np.ones(len(a))])
    a[:, 1] = (a[:, 1] + k) % num_rotations
    a[:, 2], a[:, 3] = np.round(ii).astype(np.int64), np.round(jj).astype(np.int64)
    return a


def _inside(actions: np.ndarray, height: int, width: int) -> np.ndarray:
    return (actions[:, 2] >= 0) & (actions[:, 2] < height) & (actions[:, 3] >= 0) & (actions[:, 3] < width)


def rotate_state(state: dict, action, k: int, num_rotations: int):
    """(state, action) rotated by k rotation steps, or None when the action's pixel leaves the map."""
    h, w = state["depth"].shape
    moved = _rotate_actions(action, k, num_rotations, h, w)
    if not _inside(moved, h, w)[0]:
        return None
    return _rotate_maps(state, rotation_matrix(k, num_rotations, h, w)), moved[0]


def shift_state(state: dict, action, di: int, dj: int):
    """(state, action) translated by (di, dj) pixels (emptied borders are table), or None if the pixel leaves."""
    grasp, r, i, j = (int(v) for v in action)
    h, w = state["depth"].shape
    i2, j2 = i + di, j + dj
    if not (0 <= i2 < h and 0 <= j2 < w):
        return None
    return _shift_maps(state, di, dj), np.array([grasp, r, i2, j2], np.int64)


def augment_scan(scan: dict, rng: np.random.Generator, num_rotations: int, rotations: bool = True,
                 shift_px: int = 0) -> dict:
    """A scanned state (``LabelStore.sample_scans``) turned and shifted as :func:`augment` does one sample;
    its tries move with it and those that leave the map are dropped."""
    state, actions = scan["state"], np.asarray(scan["actions"], np.int64)
    h, w = state["depth"].shape
    if rotations:
        k = int(rng.integers(num_rotations))
        if k:
            state = _rotate_maps(state, rotation_matrix(k, num_rotations, h, w))
            actions = _rotate_actions(actions, k, num_rotations, h, w)
    if shift_px > 0:
        di, dj = (int(v) for v in rng.integers(-shift_px, shift_px + 1, size=2))
        if di or dj:
            state = _shift_maps(state, di, dj)
            actions = actions + np.array([0, 0, di, dj], np.int64)
    keep = _inside(actions, h, w)
    return {**scan, "state": state, "actions": actions[keep], "rewards": np.asarray(scan["rewards"])[keep],
            "held": np.asarray(scan["held"])[keep]}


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
