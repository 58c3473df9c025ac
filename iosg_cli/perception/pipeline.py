"""segment -> crops -> similarity -> the S image, painted and projected like colour and depth.

``truth`` (simulator ground truth, a GroundTruth) is only for the privileged oracle backends
and for labelling segments with object ids in experiments; real-robot perception runs without it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from iosg_cli.geometry import project_map
from iosg_cli.perception.crops import crop_segment
from iosg_cli.perception.registry import SEGMENTERS, SIMILARITY, Backend
from iosg_cli.perception.segmenters import paint, validate_masks
from iosg_cli.perception.similarity import Reference, Segment, validate_scores
from iosg_cli.types import GroundTruth, Observation


@dataclass
class SimilarityResult:
    segments: list[Segment]
    scores: np.ndarray
    image: np.ndarray        # (h, w) camera-image S
    heightmap: np.ndarray    # (H, W) S projected onto the workspace grid


def make_segments(obs: Observation, masks: list[np.ndarray], crop_size: int,
                  truth: GroundTruth | None = None) -> list[Segment]:
    segs = []
    for m in masks:
        obj = None
        if truth is not None:
            ids, counts = np.unique(truth.segmentation[m], return_counts=True)
            ids, counts = ids[ids >= 0], counts[ids >= 0]
            obj = int(ids[np.argmax(counts)]) if len(ids) else None
        segs.append(Segment(m, crop_segment(obs.rgb, obs.depth, m, crop_size), obj))
    return segs


def observation_reference(obs: Observation, crop_size: int = 32, truth: GroundTruth | None = None) -> Reference:
    """The observation's reference view as a crop (with the simulator's target id when ``truth`` is given)."""
    view = obs.reference_view
    if view is None or not view.mask.any():
        raise ValueError("the observation has no reference view of the target")
    target = truth.target_id if truth is not None else None
    return Reference(crop_segment(view.rgb, view.depth, view.mask, crop_size), target)


def _crop_size(sim: Backend, default: int) -> int:
    """The crop side a backend asks for (``crop_size``), checked: an integer from 8 to 512."""
    size = getattr(sim.obj, "crop_size", default)
    if isinstance(size, bool) or not isinstance(size, (int, np.integer)) or not 8 <= size <= 512:
        raise sim.error(f"has crop_size {size!r}; it must be an integer from 8 to 512")
    return int(size)


def segment(seg: Backend, obs: Observation, truth: GroundTruth | None = None) -> list[np.ndarray]:
    """The backend's non-empty instance masks, checked (list of bool masks of the image's shape)."""
    masks = seg.call("segment", obs.rgb, obs.depth, obs.camera, truth=truth)
    try:
        return validate_masks(masks, obs.depth.shape)
    except ValueError as exc:
        raise seg.error(str(exc)) from None


def score(sim: Backend, reference: Reference, segments: list[Segment]) -> np.ndarray:
    """The backend's scores, checked: one finite number in [0, 1] per segment."""
    if not segments:
        return np.zeros(0, np.float32)
    try:
        return validate_scores(sim.call("score", reference, segments), len(segments))
    except ValueError as exc:
        raise sim.error(str(exc)) from None


def similarity_map(obs: Observation, reference: Reference, segmenter="depth", similarity="color-hist",
                   crop_size: int = 32, truth: GroundTruth | None = None) -> SimilarityResult:
    """Run a segmenter and a similarity backend (names, ``Backend``s or objects) on one observation."""
    seg = SEGMENTERS.build(segmenter) if isinstance(segmenter, str) else SEGMENTERS.wrap(segmenter)
    sim = SIMILARITY.build(similarity) if isinstance(similarity, str) else SIMILARITY.wrap(similarity)
    crop_size = _crop_size(sim, crop_size)
    if reference.crop.rgb.shape[0] != crop_size and obs.reference_view is not None:
        reference = observation_reference(obs, crop_size, truth)
    masks = segment(seg, obs, truth)
    segments = make_segments(obs, masks, crop_size, truth)
    scores = score(sim, reference, segments)
    image = paint(masks, scores, obs.depth.shape)
    return SimilarityResult(segments, scores, image, project_map(image, obs.heightmaps.source, fill=0.0))


def make_perceiver(similarity: str | None, segmenter: str = "depth", model: str | None = None):
    """``perceive(obs, truth=None) -> obs`` filling ``obs.similarity`` with the backend's S heightmap.

    Without a similarity backend observations pass unchanged. ``truth`` reaches only the
    backends that need it (the oracle ones).
    """
    if not similarity:
        return lambda obs, truth=None: obs
    options = {"model": model} if model else {}
    seg, sim = SEGMENTERS.build(segmenter), SIMILARITY.build(similarity, **options)

    def perceive(obs: Observation, truth: GroundTruth | None = None) -> Observation:
        if obs.reference_view is not None and obs.reference_view.mask.any():
            obs.similarity = similarity_map(obs, observation_reference(obs, truth=truth), seg, sim,
                                            truth=truth).heightmap
        return obs

    return perceive
