"""A similarity backend comparing mask shape (Hu moments) and mean colour."""

from __future__ import annotations

import cv2
import numpy as np


class ShapeColorSimilarity:
    """score = exp(-(shape distance + colour distance)); higher means more alike.

    The contract: ``score(reference, segments)`` gets ``reference.crop`` and each
    ``segment.crop`` (rgb, rel_depth, mask arrays) and returns one number in
    [0, 1] per segment.
    """

    name = "shape-color"

    def __init__(self, colour_weight: float = 4.0):
        self.colour_weight = colour_weight

    @staticmethod
    def _features(crop):
        mask = crop.mask.astype(np.uint8)
        hu = cv2.HuMoments(cv2.moments(mask, binaryImage=True)).ravel()
        hu = -np.sign(hu) * np.log10(np.abs(hu) + 1e-12)
        colour = crop.rgb[crop.mask].mean(axis=0) / 255.0 if crop.mask.any() else np.zeros(3)
        return hu[:4], colour

    def score(self, reference, segments):
        ref_hu, ref_col = self._features(reference.crop)
        out = []
        for seg in segments:
            hu, col = self._features(seg.crop)
            d = np.abs(hu - ref_hu).mean() / 10.0 + self.colour_weight * np.linalg.norm(col - ref_col)
            out.append(float(np.exp(-d)))
        return np.array(out, dtype=np.float32)
