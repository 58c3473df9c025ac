"""A segmenter that splits everything above the table into colour clusters (k-means in Lab)."""

from __future__ import annotations

import cv2
import numpy as np


class ColorClusterSegmenter:
    """Foreground = depth well above the table's median depth; instances = connected parts of colour clusters.

    The contract: ``segment(rgb, depth, camera, truth=None)`` returns a list of
    boolean masks the size of the image, one per object.
    """

    name = "color-clusters"

    def __init__(self, clusters: int = 8, min_pixels: int = 60, min_height: float = 0.006):
        self.clusters, self.min_pixels, self.min_height = clusters, min_pixels, min_height

    def segment(self, rgb, depth, camera, truth=None):
        valid = np.isfinite(depth) & (depth > 0)
        table = np.median(depth[valid])
        fg = valid & (depth < table - self.min_height)
        if fg.sum() < self.min_pixels:
            return []
        lab = cv2.cvtColor(rgb.astype(np.uint8), cv2.COLOR_RGB2LAB)[fg].astype(np.float32)
        k = min(self.clusters, len(lab))
        criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 20, 1.0)
        cv2.setRNGSeed(0)
        _, labels, _ = cv2.kmeans(lab, k, None, criteria, 2, cv2.KMEANS_PP_CENTERS)
        label_img = np.full(depth.shape, -1, np.int32)
        label_img[fg] = labels.ravel()
        masks = []
        for c in range(k):
            n, comp = cv2.connectedComponents((label_img == c).astype(np.uint8))
            for j in range(1, n):
                m = comp == j
                if m.sum() >= self.min_pixels:
                    masks.append(m)
        return masks
