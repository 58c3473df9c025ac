"""Built-in segmenters: ``oracle`` (simulator ids) and ``depth`` (table removal + splitting, no training)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from iosg_cli.types import CameraInfo, GroundTruth


class OracleSegmenter:
    """One mask per object the simulator says is visible (needs ground truth)."""

    name = "oracle"

    def __init__(self, min_pixels: int = 20):
        self.min_pixels = min_pixels

    def segment(self, rgb, depth, camera: CameraInfo, truth: GroundTruth | None = None) -> list[np.ndarray]:
        if truth is None:
            raise ValueError("the oracle segmenter needs simulator ground truth; use 'depth' on real data")
        ids, counts = np.unique(truth.segmentation[truth.segmentation >= 0], return_counts=True)
        return [truth.segmentation == i for i, c in zip(ids, counts) if c >= self.min_pixels]


@dataclass
class DepthSegmenterConfig:
    plane_threshold: float = 0.004      # metres from the table plane still counted as table
    min_height: float = 0.004           # foreground: this far above the plane
    depth_edge: float = 0.008           # metres of depth jump between neighbours that separates objects
    color_edge: tuple[int, int] = (20, 50)    # Canny thresholds on the Lab chroma channels
    min_pixels: int = 60
    fragment_pixels: int = 250         # touching segments under this size across no depth edge are joined
    unseeded_pixels: int = 120         # foreground this large that no colour seed reaches gets a seed of its own
    ransac_iterations: int = 150
    seed: int = 0


class DepthSegmenter:
    """Class-agnostic RGB-D instances: RANSAC table plane, then split by depth and colour edges.

    Works on any calibrated RGB-D image (no training, no simulator): points
    far enough above the dominant plane are foreground; depth discontinuities
    and strong colour edges cut it into seeds; a watershed on the colour
    gradient gives every foreground pixel back to its seed.
    """

    name = "depth"

    def __init__(self, **options):
        self.config = DepthSegmenterConfig(**options)

    def table_plane(self, points: np.ndarray) -> np.ndarray:
        """(a, b, c, d) of the dominant plane a x + b y + c z + d = 0 (unit normal toward the camera)."""
        cfg = self.config
        rng = np.random.default_rng(cfg.seed)
        sample = points[rng.choice(len(points), size=min(len(points), 4000), replace=False)]
        best, best_count = None, -1
        for _ in range(cfg.ransac_iterations):
            p = sample[rng.choice(len(sample), 3, replace=False)]
            n = np.cross(p[1] - p[0], p[2] - p[0])
            norm = np.linalg.norm(n)
            if norm < 1e-9:
                continue
            n /= norm
            d = -n @ p[0]
            count = int((np.abs(sample @ n + d) < cfg.plane_threshold).sum())
            if count > best_count:
                best, best_count = np.append(n, d), count
        n, d = best[:3], best[3]
        inliers = sample[np.abs(sample @ n + d) < cfg.plane_threshold]
        centroid = inliers.mean(axis=0)
        _, _, vt = np.linalg.svd(inliers - centroid, full_matrices=False)
        n = vt[-1]
        if n @ (-centroid) < 0:       # camera at the origin of its own frame
            n = -n
        return np.append(n, -n @ centroid)

    def segment(self, rgb, depth, camera: CameraInfo, truth=None) -> list[np.ndarray]:
        import cv2

        from iosg_cli.geometry import validate_depth

        cfg = self.config
        depth = validate_depth(depth)
        h, w = depth.shape
        u, v = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
        pts = np.stack([(u - camera.cx) / camera.fx * depth, (v - camera.cy) / camera.fy * depth, depth], -1)
        valid = depth > 0
        plane = self.table_plane(pts[valid])
        height = pts @ plane[:3] + plane[3]
        fg = valid & (height > cfg.min_height)
        # depth discontinuities between neighbouring pixels
        dz = np.zeros_like(depth)
        dz[:, 1:] = np.maximum(dz[:, 1:], np.abs(np.diff(depth, axis=1)))
        dz[1:, :] = np.maximum(dz[1:, :], np.abs(np.diff(depth, axis=0)))
        edges = dz > cfg.depth_edge
        depth_edges = cv2.dilate(edges.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
        grey = cv2.cvtColor(rgb[..., :3].astype(np.uint8), cv2.COLOR_RGB2GRAY)
        # colour edges on chromaticity (r, g over r + g + b): shading across one surface changes
        # brightness, not chromaticity
        rgbf = rgb[..., :3].astype(np.float32)
        chroma = rgbf / (rgbf.sum(axis=-1, keepdims=True) + 30.0)
        for ch in (0, 1):
            edges |= cv2.Canny(np.clip(chroma[..., ch] * 510, 0, 255).astype(np.uint8), *cfg.color_edge) > 0
        edges = cv2.dilate(edges.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
        seeds = (fg & ~edges).astype(np.uint8)
        n, labels, stats, _ = cv2.connectedComponentsWithStats(seeds, connectivity=4)
        markers = np.zeros((h, w), np.int32)
        keep = 0
        for k in range(1, n):
            if stats[k, cv2.CC_STAT_AREA] >= cfg.min_pixels // 3:
                keep += 1
                markers[labels == k] = keep
        # a surface whose texture shatters it into colour fragments too small to seed (a mottled fruit, a
        # printed label) gets a seed from the part of its depth-cut region that no colour seed reaches
        seeded = cv2.dilate((markers > 0).astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
        unseeded = (fg & ~depth_edges & ~seeded).astype(np.uint8)
        n, labels, stats, _ = cv2.connectedComponentsWithStats(unseeded, connectivity=4)
        for k in range(1, n):
            if stats[k, cv2.CC_STAT_AREA] >= cfg.unseeded_pixels:
                keep += 1
                markers[labels == k] = keep
        if keep == 0:
            return []
        markers[~fg] = keep + 1                      # background marker
        cv2.watershed(cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR), markers)
        masks = []
        lines = markers == -1                        # watershed boundaries go to the object they touch
        kernel = np.ones((3, 3), np.uint8)
        for k in range(1, keep + 1):
            m = markers == k
            m = (m | (cv2.dilate(m.astype(np.uint8), kernel) > 0) & lines) & fg
            if m.sum():
                masks.append(m)
        masks = merge_fragments(masks, depth_edges, cfg.fragment_pixels)
        return [m for m in masks if m.sum() >= cfg.min_pixels]


def merge_fragments(masks: list[np.ndarray], depth_edges: np.ndarray, fragment_pixels: int) -> list[np.ndarray]:
    """Join touching fragments (segments under ``fragment_pixels``) across no depth edge, smallest first.

    A checker or a print cut by colour edges falls apart into small pieces of one surface; they are joined
    to each other (and to what they already formed), never to a whole segment, so a small visible part of
    an object is not swallowed by the neighbour it touches.
    """
    import cv2

    if not masks or fragment_pixels <= 0:
        return masks
    h, w = masks[0].shape
    labels = np.full((h, w), -1, np.int32)
    boxes = []                                   # (r0, r1, c0, c1) of each segment, one pixel of margin
    for k, m in enumerate(masks):
        labels[m] = k
        rows, cols = np.flatnonzero(m.any(axis=1)), np.flatnonzero(m.any(axis=0))
        boxes.append((max(rows[0] - 1, 0), min(rows[-1] + 2, h), max(cols[0] - 1, 0), min(cols[-1] + 2, w)))
    sizes = np.bincount(labels[labels >= 0], minlength=len(masks))
    joined = np.zeros(len(masks), bool)
    kernel = np.ones((3, 3), np.uint8)
    while True:
        merge = None
        for k in sorted(np.flatnonzero((sizes > 0) & (sizes < fragment_pixels)), key=lambda k: sizes[k]):
            r0, r1, c0, c1 = boxes[k]
            own = labels[r0:r1, c0:c1] == k
            ring = (cv2.dilate(own.astype(np.uint8), kernel) > 0) & ~own & ~depth_edges[r0:r1, c0:c1]
            near = labels[r0:r1, c0:c1][ring]
            counts = np.bincount(near[near >= 0], minlength=len(masks))
            counts[k] = 0
            counts[~((sizes < fragment_pixels) | joined)] = 0      # fragments join fragments, never a whole segment
            j = int(np.argmax(counts))
            if counts[j] >= 3:
                merge = int(k), j
                break
        if merge is None:
            return [labels == k for k in range(len(masks)) if sizes[k] > 0]
        k, j = merge
        r0, r1, c0, c1 = boxes[k]
        window = labels[r0:r1, c0:c1]
        window[window == k] = j
        boxes[j] = (min(boxes[j][0], r0), max(boxes[j][1], r1), min(boxes[j][2], c0), max(boxes[j][3], c1))
        sizes[j] += sizes[k]
        sizes[k] = 0
        joined[j] = True


def paint(masks: list[np.ndarray], scores, shape) -> np.ndarray:
    """The similarity image S: every mask painted with its score (the higher score where masks overlap)."""
    out = np.zeros(shape, dtype=np.float32)
    for mask, score in zip(masks, scores):
        out[mask] = np.maximum(out[mask], float(score))
    return out


def mask_iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.logical_or(a, b).sum()
    return float(np.logical_and(a, b).sum() / union) if union else 0.0


def match_instances(pred: list[np.ndarray], truth: list[np.ndarray], threshold: float = 0.5):
    """Greedy one-to-one matching by IoU; returns [(truth index, pred index, iou)] of matches above threshold."""
    pairs = sorted(((mask_iou(t, p), ti, pi) for ti, t in enumerate(truth) for pi, p in enumerate(pred)), reverse=True)
    used_t, used_p, out = set(), set(), []
    for iou, ti, pi in pairs:
        if iou < threshold:
            break
        if ti in used_t or pi in used_p:
            continue
        used_t.add(ti)
        used_p.add(pi)
        out.append((ti, pi, iou))
    return out


def validate_masks(masks, shape: tuple[int, int]) -> list[np.ndarray]:
    """The non-empty masks of ``masks``, each a bool array of the image's ``shape``; ValueError otherwise."""
    wanted = f"a list of boolean masks of the image's shape {tuple(shape)}"
    if isinstance(masks, np.ndarray) and masks.ndim == 3:
        masks = list(masks)
    if not isinstance(masks, (list, tuple)):
        raise ValueError(f"returned {'None' if masks is None else f'a {type(masks).__name__}'} instead of {wanted}")
    for k, m in enumerate(masks):
        if not isinstance(m, np.ndarray):
            raise ValueError(f"returned a {type(m).__name__} as mask {k}, expected {wanted}")
        if m.dtype != np.bool_:
            raise ValueError(f"returned mask {k} of dtype {m.dtype}, expected bool (e.g. labels == k)")
        if m.shape != tuple(shape):
            raise ValueError(f"returned mask {k} of shape {m.shape}, expected the image's shape {tuple(shape)}")
    return [m for m in masks if m.any()]        # an empty mask shows no object: nothing to crop or score
