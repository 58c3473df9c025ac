"""Inputs of the coordinator: the five domain features and the grasp-centred depth crop m_t (numpy + OpenCV).

Conventions (DESIGN.md): pixel (row i, col j); yaw theta turns the world x axis
(heightmap columns) towards y (rows). A grasp at yaw theta closes its jaws along
(cos theta, sin theta) in (col, row) steps.
"""

from __future__ import annotations

import math

import numpy as np

FEATURE_NAMES = ("q_g", "q_p", "r_b", "n_b", "c_g")
CROP_RADIUS = 30     # m_t: depth heightmap within 30 px of the best grasp pixel


def crop_size(radius: int = CROP_RADIUS) -> int:
    return 2 * radius + 1


def grasp_crop(depth_hm: np.ndarray, i: int, j: int, theta: float, radius: int = CROP_RADIUS) -> np.ndarray:
    """(2r+1, 2r+1) float32 crop of ``depth_hm`` centred on pixel (i, j), turned by -theta.

    Crop pixel (u, v) with offsets du = u - r, dv = v - r samples the heightmap at
    row i + dv sin(theta) + du cos(theta), col j + dv cos(theta) - du sin(theta): the
    jaw closing direction becomes the crop's x axis (columns) and (i, j) its centre
    pixel. Bilinear sampling; pixels off the heightmap are 0 (the table height).
    """
    import cv2

    depth_hm = np.asarray(depth_hm, dtype=np.float32)
    if depth_hm.ndim != 2:
        raise ValueError(f"depth heightmap must be 2-D (H, W), got shape {depth_hm.shape}")
    if radius < 0:
        raise ValueError(f"radius must be >= 0, got {radius}")
    c, s = math.cos(theta), math.sin(theta)
    # destination (x = v, y = u) -> source (x = col, y = row)
    matrix = np.array([[c, -s, j - radius * c + radius * s],
                       [s, c, i - radius * s - radius * c]], dtype=np.float64)
    size = crop_size(radius)
    return cv2.warpAffine(depth_hm, matrix, (size, size), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                          borderMode=cv2.BORDER_CONSTANT, borderValue=0.0).astype(np.float32)


def coordinator_features(q_g: float, q_p: float, r_b: float, n_b: float, c_g: float) -> np.ndarray:
    """The five domain features in the model's order (q_g, q_p, r_b, n_b, c_g) as float32 (5,)."""
    values = np.array([q_g, q_p, r_b, n_b, c_g], dtype=np.float32)
    if not np.isfinite(values).all():
        bad = [n for n, v in zip(FEATURE_NAMES, values) if not np.isfinite(v)]
        raise ValueError(f"coordinator features must be finite, got {', '.join(bad)} = "
                         f"{', '.join(str(values[FEATURE_NAMES.index(n)]) for n in bad)}")
    return values


def _window(mask: np.ndarray, margin: int = 0) -> tuple[slice, slice] | None:
    """Rows and columns of the bounding box of ``mask`` grown by ``margin`` (within the map); None if empty."""
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if rows.size == 0:
        return None
    h, w = mask.shape
    return (slice(max(0, rows[0] - margin), min(h, rows[-1] + margin + 1)),
            slice(max(0, cols[0] - margin), min(w, cols[-1] + margin + 1)))


def estimated_target_mask(similarity: np.ndarray, threshold: float = 0.5) -> np.ndarray:
    """The 8-connected region of ``similarity >= threshold`` with the highest mean similarity (bool (H, W)).

    Ties in the mean go to the larger region; all False when no pixel reaches the threshold.
    """
    import cv2

    sim = np.asarray(similarity, dtype=np.float32)
    if sim.ndim != 2:
        raise ValueError(f"similarity map must be 2-D (H, W), got shape {sim.shape}")
    above = sim >= threshold                      # NaN never passes
    box = _window(above)
    out = np.zeros(sim.shape, dtype=bool)
    if box is None:
        return out
    # components inside the bounding box of the pixels above: the same regions, labelled in the same
    # (raster) order, as over the whole map
    above, sim = above[box], sim[box]
    n, labels = cv2.connectedComponents(above.astype(np.uint8), connectivity=8)
    flat = labels.ravel()
    sums = np.bincount(flat, weights=np.where(above, sim, 0.0).ravel(), minlength=n)
    counts = np.bincount(flat, minlength=n)
    means = sums[1:] / counts[1:]
    order = np.lexsort((-counts[1:], -means))     # highest mean first, then largest area
    out[box] = labels == int(order[0]) + 1
    return out


def features_from_maps(q_g: float, q_p: float, similarity: np.ndarray, depth_hm: np.ndarray, c_g: int,
                       threshold: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """(features (5,), estimated target mask): r_b, n_b from the border ring of the mask estimated from S."""
    from iosg_cli.tasks.features import BORDER_RING_PX, border_occupancy   # here: iosg_cli.tasks pulls in the scene package

    mask = estimated_target_mask(similarity, threshold)
    depth_hm = np.asarray(depth_hm)
    box = _window(mask, BORDER_RING_PX)           # the ring lies within the mask's box grown by its width
    r_b, n_b = (0.0, 0.0) if box is None else border_occupancy(mask[box], depth_hm[box], BORDER_RING_PX)
    return coordinator_features(q_g, q_p, r_b, n_b, c_g), mask
