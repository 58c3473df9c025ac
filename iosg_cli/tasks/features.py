"""Domain features of GTI / IOSG computed from heightmaps and masks (pure functions)."""

from __future__ import annotations

import numpy as np

from iosg_cli.types import Workspace

OCCUPIED_RANGE = (0.02, 0.30)   # heights (m) that count as an object in the border ring
BORDER_RING_PX = 10             # GTI's border ring around the target mask (r_b, n_b)


def dilate(mask: np.ndarray, radius_px: int) -> np.ndarray:
    import cv2

    if radius_px <= 0:
        return mask.astype(bool)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius_px + 1, 2 * radius_px + 1))
    return cv2.dilate(mask.astype(np.uint8), kernel) > 0


def border_ring(mask: np.ndarray, width_px: int = BORDER_RING_PX) -> np.ndarray:
    """Ring ``width_px`` wide around ``mask``: dilate by the width, subtract the mask."""
    return dilate(mask, width_px) & ~mask.astype(bool)


def border_occupancy(mask: np.ndarray, depth_hm: np.ndarray, width_px: int = BORDER_RING_PX,
                     height_range: tuple[float, float] = OCCUPIED_RANGE) -> tuple[float, float]:
    """GTI's (r_b, n_b): occupied fraction of the ring, and occupied ring pixels / mask area."""
    mask = mask.astype(bool)
    area = int(mask.sum())
    if area == 0:
        return 0.0, 0.0
    ring = border_ring(mask, width_px)
    occupied = ring & (depth_hm > height_range[0]) & (depth_hm < height_range[1])
    n_ring = int(ring.sum())
    n_occ = int(occupied.sum())
    return (n_occ / n_ring if n_ring else 0.0), n_occ / area


def count_clusters(depth_hm: np.ndarray, min_height: float = 0.01, gap_px: int = 3, min_pixels: int = 20) -> int:
    """Object clusters: connected regions of occupied pixels, closing gaps up to ``gap_px``."""
    import cv2

    occupied = dilate(depth_hm > min_height, gap_px).astype(np.uint8)
    n, _, stats, _ = cv2.connectedComponentsWithStats(occupied, connectivity=8)
    return int(sum(1 for k in range(1, n) if stats[k, cv2.CC_STAT_AREA] >= min_pixels))


def objects_on_top(seg_hm: np.ndarray, footprint: np.ndarray, target_id: int | None, min_pixels: int = 15) -> int:
    """How many other objects are seen over the target's footprint (lying on or above it)."""
    if target_id is None or not footprint.any():
        return 0
    ids, counts = np.unique(seg_hm[footprint], return_counts=True)
    return int(sum(1 for i, c in zip(ids, counts) if i >= 0 and i != target_id and c >= min_pixels))


def path_crosses(mask: np.ndarray, start_px: tuple[float, float], end_px: tuple[float, float],
                 half_width_px: int = 3) -> bool:
    """Does a straight push path (rows, cols) sweep over any pixel of ``mask``?"""
    import cv2

    canvas = np.zeros(mask.shape, dtype=np.uint8)
    p0 = (int(round(start_px[1])), int(round(start_px[0])))
    p1 = (int(round(end_px[1])), int(round(end_px[0])))
    cv2.line(canvas, p0, p1, 1, thickness=max(1, 2 * half_width_px + 1))
    return bool((canvas.astype(bool) & mask.astype(bool)).any())


def visibility_threshold(ws: Workspace, area_m2: float = 8e-4) -> int:
    """Protocol: visible over 200 pixels at 2 mm, i.e. 8 cm^2, at any resolution."""
    return ws.pixels_for_area(area_m2)
