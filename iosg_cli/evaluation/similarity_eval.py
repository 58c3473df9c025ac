"""Scene-level similarity: does the true target's segment get the highest score, as the policy sees it?

For every scene and trial the scene is loaded and settled as ``iosg eval`` loads it (same per-trial
seeds), the segmenter cuts the camera image into instances, the similarity backend scores each
against the reference image, and the simulator's segmentation says which segments show the target
(a segment shows the object most of its pixels belong to). A trial credits 1 when a target segment
alone has the top score, 1/k when it shares it with k-1 others, 0 otherwise (also when the
segmenter gave the target no segment of its own); the rank is 1 + the number of other segments
scoring above the best target segment. Trials where the target is hidden from the camera are
counted apart: nothing can be ranked there.
"""

from __future__ import annotations

import re
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

PICTURES_MARKER = "iosg-similarity.json"
PICTURE = re.compile(r"^[A-Za-z0-9._-]+\.png$")


@dataclass(frozen=True)
class SimilarityEvalConfig:
    segmenter: str = "depth"
    similarity: str = "tsn"
    model: str | None = None          # checkpoint for the similarity backend (tsn: a folder or zoo:NAME)
    trials: int = 10
    seed: int = 0
    min_target_px: int = 30           # camera pixels of the target below which it counts as hidden


@dataclass
class TrialRanking:
    scene: str
    trial: int
    seed: int
    segments: int
    target_px: int                    # target pixels visible in the camera image
    target_segments: int              # segments that mostly show the target
    hidden: bool                      # target not visible enough to be ranked
    credit: float                     # top-1 credit: 1, 1/k for a k-way tie, 0
    rank: int | None                  # None: no segment shows the target
    target_score: float | None
    best_other: float | None          # highest score among segments of other objects
    scores: list = field(default_factory=list)


def rank_target(scores: np.ndarray, is_target: np.ndarray) -> tuple[float, int | None, float | None, float | None]:
    """(credit, rank, best target score, best other score) of one trial's scores."""
    scores = np.asarray(scores, dtype=np.float64)
    is_target = np.asarray(is_target, dtype=bool)
    others = scores[~is_target]
    best_other = float(others.max()) if len(others) else None
    if not is_target.any():
        return 0.0, None, None, best_other
    t = float(scores[is_target].max())
    above = int(np.count_nonzero(others > t))
    tied = int(np.count_nonzero(others == t))
    credit = 0.0 if above else 1.0 / (1 + tied)
    return credit, 1 + above, t, best_other


def _trial(env, scene, trial: int, cfg: SimilarityEvalConfig, seg, sim) -> tuple[TrialRanking, object, object]:
    from iosg_cli.evaluation.runner import trial_seed
    from iosg_cli.perception.pipeline import observation_reference, similarity_map

    seed = trial_seed(cfg.seed, scene.name, trial)
    env.load(scene, np.random.default_rng(seed))
    obs, truth = env.observe(), env.truth()
    target_px = int(np.count_nonzero(truth.segmentation == truth.target_id)) if truth.target_id is not None else 0
    if target_px < cfg.min_target_px or obs.reference_view is None or not obs.reference_view.mask.any():
        return TrialRanking(scene.name, trial, seed, 0, target_px, 0, True, 0.0, None, None, None), obs, None
    result = similarity_map(obs, observation_reference(obs, truth=truth), seg, sim, truth=truth)
    is_target = np.array([s.object_id == truth.target_id for s in result.segments], dtype=bool)
    credit, rank, t, other = rank_target(result.scores, is_target)
    ranking = TrialRanking(scene.name, trial, seed, len(result.segments), target_px, int(is_target.sum()), False,
                           credit, rank, t, other, [round(float(s), 4) for s in result.scores])
    return ranking, obs, (result, is_target)


def summarise_rankings(rankings: list[TrialRanking]) -> dict:
    """Top-1 rate, mean rank and counts over the trials where the target could be ranked."""
    ranked = [r for r in rankings if not r.hidden]
    found = [r for r in ranked if r.rank is not None]
    margins = [r.target_score - r.best_other for r in found if r.best_other is not None]
    return {"trials": len(rankings), "ranked": len(ranked), "hidden": len(rankings) - len(ranked),
            "no_target_segment": len(ranked) - len(found),
            "top1": (sum(r.credit for r in ranked) / len(ranked)) if ranked else None,
            "mean_rank": (float(np.mean([r.rank for r in found])) if found else None),
            "mean_segments": (float(np.mean([r.segments for r in ranked])) if ranked else None),
            "median_margin": (float(np.median(margins)) if margins else None)}


def scene_picture(obs, result, is_target: np.ndarray, title: str) -> np.ndarray:
    """Camera image with S painted over the segments, every score written on its segment, the target outlined."""
    import cv2

    from iosg_cli.evaluation.record import _fit, _label, similarity_colormap

    rgb = obs.rgb.copy()
    heat = similarity_colormap(result.image)
    covered = np.zeros(rgb.shape[:2], bool)
    for s in result.segments:
        covered |= s.mask
    blend = rgb.copy()
    blend[covered] = (0.45 * rgb[covered] + 0.55 * heat[covered]).astype(np.uint8)
    scale = 2
    big = cv2.resize(blend, (rgb.shape[1] * scale, rgb.shape[0] * scale), interpolation=cv2.INTER_NEAREST)
    top = int(np.argmax(result.scores)) if len(result.scores) else -1
    for k, (s, score) in enumerate(zip(result.segments, result.scores)):
        mask = cv2.resize(s.mask.astype(np.uint8), (big.shape[1], big.shape[0]), interpolation=cv2.INTER_NEAREST)
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        colour = (40, 230, 40) if is_target[k] else ((255, 60, 60) if k == top else (255, 255, 255))
        cv2.drawContours(big, contours, -1, colour, 2 if (is_target[k] or k == top) else 1)
        ys, xs = np.nonzero(mask)
        org = (int(xs.mean()) - 14, int(ys.mean()) + 5)
        cv2.putText(big, f"{score:.2f}", org, cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(big, f"{score:.2f}", org, cv2.FONT_HERSHEY_SIMPLEX, 0.5, colour, 1, cv2.LINE_AA)
    height = big.shape[0]
    tiles = [_label(big, title + "  (green: target, red: top score)"),
             _label(_fit(heat, height), "S (camera)")]
    if obs.reference is not None:
        tiles.append(_label(_fit(obs.reference, height // 2), "reference"))
        tiles[-1] = np.concatenate([tiles[-1], np.full((height - tiles[-1].shape[0], tiles[-1].shape[1], 3), 255,
                                                       np.uint8)])
    gap = np.full((height, 4, 3), 255, np.uint8)
    parts = []
    for k, tile in enumerate(tiles):
        parts += [tile] + ([gap] if k < len(tiles) - 1 else [])
    return np.concatenate(parts, axis=1)


def evaluate_similarity(scene_files: list[Path], cfg: SimilarityEvalConfig, pictures: Path | None = None,
                        progress: Callable[[TrialRanking], None] | None = None, similarity_backend=None) -> dict:
    """Rank the target's segment on every trial of every scene; one picture per scene (its first ranked trial).

    ``similarity_backend``: an object with ``score`` used instead of building ``cfg.similarity``.
    """
    from iosg_cli.fileio import safe_file_name, write_png
    from iosg_cli.perception.registry import SEGMENTERS, SIMILARITY
    from iosg_cli.scene.loader import load_scene
    from iosg_cli.sim.env import TabletopEnv

    options = {"model": cfg.model} if cfg.model else {}
    seg = SEGMENTERS.build(cfg.segmenter)
    sim = (SIMILARITY.build(cfg.similarity, **options) if similarity_backend is None
           else SIMILARITY.wrap(similarity_backend))
    rankings: list[TrialRanking] = []
    cases = []
    with TabletopEnv() as env:
        for path in scene_files:
            scene = load_scene(path)
            mine, drawn = [], False
            for trial in range(cfg.trials):
                ranking, obs, scored = _trial(env, scene, trial, cfg, seg, sim)
                mine.append(ranking)
                if pictures is not None and scored is not None and not drawn:
                    result, is_target = scored
                    title = f"{scene.name} trial {trial}: rank {ranking.rank or '-'}"
                    write_png(pictures / f"{safe_file_name(scene.name)}.png", scene_picture(obs, result, is_target, title))
                    drawn = True
                if progress:
                    progress(ranking)
            rankings += mine
            cases.append({"scene": scene.name, "file": str(path), **summarise_rankings(mine)})
    return {"config": asdict(cfg), "cases": cases, "overall": summarise_rankings(rankings),
            "trials": [asdict(r) for r in rankings]}


def is_previous_pictures(folder: Path) -> bool:
    """A folder ``iosg eval-similarity --pictures`` wrote: its marker and scene pictures only."""
    from iosg_cli.fileio import read_marker

    if (read_marker(folder / PICTURES_MARKER) or {}).get("command") != "eval-similarity":
        return False
    return all(e.name == PICTURES_MARKER or (PICTURE.match(e.name) and e.is_file() and not e.is_symlink())
               for e in folder.iterdir())
