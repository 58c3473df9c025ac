"""Segment crops: the square RGB-D + mask patch a similarity model looks at."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DEPTH_RANGE = 0.05   # metres of relative depth mapped to [-1, 1]


@dataclass
class Crop:
    """A square patch around one segment: rgb (s, s, 3) uint8, rel_depth (s, s) float32 in [-1, 1], mask (s, s) bool."""

    rgb: np.ndarray
    rel_depth: np.ndarray
    mask: np.ndarray

    def channels(self, mode: str = "crop-rgbd") -> np.ndarray:
        """(C, s, s) float32 network input: 'rgb', 'rgbd' (bounding-box crop) or 'crop-rgbd' (background removed)."""
        rgb = self.rgb.astype(np.float32).transpose(2, 0, 1) / 255.0
        depth = self.rel_depth[None].astype(np.float32)
        if mode == "rgb":
            return rgb
        if mode == "rgbd":
            return np.concatenate([rgb, depth])
        if mode == "crop-rgbd":
            m = self.mask[None].astype(np.float32)
            return np.concatenate([rgb * m, depth * m])
        raise ValueError(f"unknown input mode {mode!r}; use rgb, rgbd or crop-rgbd")


def bbox(mask: np.ndarray) -> tuple[int, int, int, int] | None:
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    if len(rows) == 0:
        return None
    return int(rows[0]), int(cols[0]), int(rows[-1]) + 1, int(cols[-1]) + 1


def crop_segment(rgb: np.ndarray, depth: np.ndarray, mask: np.ndarray, size: int = 32, margin: float = 0.15) -> Crop:
    """Square crop around ``mask`` (with a margin), resized to ``size``; depth relative to the segment's median."""
    import cv2

    box = bbox(mask)
    if box is None:
        raise ValueError("empty segment mask")
    r0, c0, r1, c1 = box
    side = int(max(r1 - r0, c1 - c0) * (1 + 2 * margin)) + 2
    cr, cc = (r0 + r1) // 2, (c0 + c1) // 2
    h, w = mask.shape
    top, left = cr - side // 2, cc - side // 2
    pad = max(0, -top, -left, top + side - h, left + side - w)
    if pad:
        rgb = np.pad(rgb, ((pad, pad), (pad, pad), (0, 0)))
        depth = np.pad(depth, pad)
        mask = np.pad(mask, pad)
        top, left = top + pad, left + pad
    sl = (slice(top, top + side), slice(left, left + side))
    m = mask[sl]
    d = depth[sl].astype(np.float32)
    valid = m & (d > 0)
    ref = float(np.median(d[valid])) if valid.any() else float(np.median(d[d > 0])) if (d > 0).any() else 0.0
    rel = np.clip((ref - d) / DEPTH_RANGE, -1.0, 1.0)   # closer to the camera = higher = positive
    rel[d <= 0] = 0.0
    rgb_c = cv2.resize(rgb[sl], (size, size), interpolation=cv2.INTER_AREA)
    rel_c = cv2.resize(rel, (size, size), interpolation=cv2.INTER_AREA)
    m_c = cv2.resize(m.astype(np.uint8), (size, size), interpolation=cv2.INTER_NEAREST) > 0
    return Crop(rgb_c, rel_c.astype(np.float32), m_c)
