"""Built-in similarity backends: ``oracle``, ``color-hist`` and ``tsn``."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from iosg_cli.perception.crops import Crop


@dataclass
class Segment:
    """One instance: its camera-image mask, its crop, and (in simulation) the object it mostly shows."""

    mask: np.ndarray
    crop: Crop
    object_id: int | None = None


@dataclass
class Reference:
    """The reference image of the target as a crop; ``object_id`` only in simulation."""

    crop: Crop
    object_id: int | None = None


class OracleSimilarity:
    """1 for the segment that shows the target, 0 elsewhere (needs simulator ids)."""

    name = "oracle"

    def score(self, reference: Reference, segments: list[Segment]) -> np.ndarray:
        if reference.object_id is None and not any(s.object_id is not None for s in segments):
            raise ValueError("the oracle similarity needs the simulator's target id")
        # with simulator ids but no target id the target has left the scene: nothing scores
        return np.array([1.0 if s.object_id == reference.object_id else 0.0 for s in segments], dtype=np.float32)


class ColorHistSimilarity:
    """Histogram intersection of hue-saturation histograms over the masked pixels."""

    name = "color-hist"

    def __init__(self, hue_bins: int = 18, sat_bins: int = 4, sharpness: float = 1.0):
        self.bins = (hue_bins, sat_bins)
        self.sharpness = sharpness

    def histogram(self, crop: Crop) -> np.ndarray:
        import cv2

        hsv = cv2.cvtColor(crop.rgb, cv2.COLOR_RGB2HSV)
        mask = crop.mask.astype(np.uint8) if crop.mask.any() else None
        hist = cv2.calcHist([hsv], [0, 1], mask, list(self.bins), [0, 180, 0, 256]).ravel()
        return hist / max(hist.sum(), 1e-9)

    def score(self, reference: Reference, segments: list[Segment]) -> np.ndarray:
        ref = self.histogram(reference.crop)
        return np.array([float(np.minimum(ref, self.histogram(s.crop)).sum()) ** self.sharpness for s in segments],
                        dtype=np.float32)


class TSNSimilarity:
    """The Target Similarity Network (``iosg_cli.models.tsn``) loaded from a checkpoint folder."""

    name = "tsn"

    def __init__(self, model: str | None = None, device: str = "cpu"):
        from iosg_cli.models.tsn import load_tsn

        self.model = load_tsn(model)
        self.device = device
        self.crop_size = self.model.config.crop_size
        self._reference_key: bytes | None = None
        self._reference_embedding = None

    def score(self, reference: Reference, segments: list[Segment]) -> np.ndarray:
        import hashlib

        crop = reference.crop
        key = hashlib.sha1(crop.rgb.tobytes() + crop.rel_depth.tobytes() + crop.mask.tobytes()).digest()
        if key != self._reference_key:          # the same target is searched for over many steps
            self._reference_key, self._reference_embedding = key, self.model.embed_reference(crop)
        return self.model.score_crops(crop, [s.crop for s in segments], self._reference_embedding)


SCORE_TOLERANCE = 1e-5     # float rounding just outside [0, 1] is clipped, anything further is refused


def _what(value) -> str:
    text = repr(value)
    return f"a {type(value).__name__} ({text[:40] + '...' if len(text) > 40 else text})"


def validate_scores(scores, count: int) -> np.ndarray:
    """``scores`` as float32 (count,) in [0, 1]; ValueError saying what is wrong otherwise."""
    wanted = f"an array of {count} scores in [0, 1]"
    if scores is None or isinstance(scores, (str, bytes, dict)):
        raise ValueError(f"returned {'None' if scores is None else _what(scores)} instead of {wanted}")
    try:
        values = np.asarray(scores, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"returned {_what(scores)} that is not {wanted}") from None
    if values.shape != (count,):
        got = f"{values.shape[0]} scores" if values.ndim == 1 else f"an array of shape {values.shape}"
        raise ValueError(f"returned {got} for {count} segments, expected {wanted}")
    bad = np.flatnonzero(~np.isfinite(values) | (values < -SCORE_TOLERANCE) | (values > 1 + SCORE_TOLERANCE))
    if len(bad):
        k = int(bad[0])
        raise ValueError(f"returned {float(values[k])!r} for segment {k} ({len(bad)} of {count} scores are NaN, "
                         f"infinite or outside [0, 1])")
    return np.clip(values, 0.0, 1.0).astype(np.float32)
