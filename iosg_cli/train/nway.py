"""N-way 1-shot matching episodes, scored fairly, with confidence intervals from resampling objects.

An episode shows one reference of a target object and one view each of the
target and of N-1 other objects, in a random order. The scorer gets credit 1
when the target's view alone has the highest score, 1/k when it shares the
highest score with k-1 others (so a scorer that gives every candidate the same
score gets exactly 1/N), and 0 otherwise. NaN scores are refused.

Episodes over a few objects are not independent samples: the uncertainty of
the accuracy comes mostly from which objects were drawn. The 95 % interval is
therefore a percentile bootstrap over target objects (resample the objects that
served as targets with replacement, recompute the accuracy over their episodes).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Callable, Sequence

import numpy as np

from iosg_cli.errors import IosgError

ScoreFn = Callable[[int, list, np.random.Generator], np.ndarray]
"""score(target, candidates, rng) -> one score per candidate (object indices; higher means 'is the target')."""

CI_METHOD = "percentile bootstrap over target objects"


@dataclass
class NWayResult:
    accuracy: float
    ci95_low: float
    ci95_high: float
    episodes: int
    ways: int
    objects: int
    target_objects: int          # objects that served as target (the bootstrap resamples these)
    ties: int                    # episodes where the target shared the top score with another candidate
    ci_method: str = CI_METHOD
    bootstrap_resamples: int = 2000
    per_object: list = field(default_factory=list)   # [{"object", "episodes", "accuracy"}] by target object

    def to_dict(self) -> dict:
        return asdict(self)


def episode_credit(scores: np.ndarray, target_pos: int) -> tuple[float, bool]:
    """(credit, tied) of one episode: 1 / (candidates sharing the top score) if the target is among them, else 0."""
    top = scores.max()
    if scores[target_pos] != top:
        return 0.0, False
    k = int(np.count_nonzero(scores == top))
    return 1.0 / k, k > 1


def object_bootstrap(targets: np.ndarray, credits: np.ndarray, resamples: int = 2000, seed: int = 0,
                     level: float = 0.95) -> tuple[float, float]:
    """Percentile interval of the accuracy when the target objects are resampled with replacement."""
    ids, inverse = np.unique(targets, return_inverse=True)
    sums = np.bincount(inverse, weights=credits, minlength=len(ids))
    counts = np.bincount(inverse, minlength=len(ids)).astype(float)
    rng = np.random.default_rng([seed, 104729])
    pick = rng.integers(len(ids), size=(resamples, len(ids)))
    acc = sums[pick].sum(axis=1) / counts[pick].sum(axis=1)
    tail = 100 * (1 - level) / 2
    lo, hi = np.percentile(acc, [tail, 100 - tail])
    return float(lo), float(hi)


def run_episodes(score: ScoreFn, n_objects: int, ways: int, episodes: int, seed: int,
                 names: Sequence[str] | None = None, source: str | None = None,
                 resamples: int = 2000) -> NWayResult:
    """Play ``episodes`` N-way episodes with ``score``; candidates in random order, ties split, NaN refused."""
    if n_objects < ways:
        raise IosgError(f"{ways}-way evaluation needs at least {ways} objects, the split has {n_objects}",
                        source=source, fix="use fewer --ways or generate more objects")
    if episodes < 1:
        raise IosgError(f"N-way evaluation needs at least one episode, got {episodes}", source=source,
                        fix="use --episodes 10 or more")
    if ways < 2:
        raise IosgError(f"N-way evaluation needs N >= 2, got {ways}", source=source, fix="use --ways 2 or more")
    rng = np.random.default_rng(seed)
    targets = np.empty(episodes, np.int64)
    credits = np.empty(episodes, np.float64)
    ties = 0
    for e in range(episodes):
        target = int(rng.integers(n_objects))
        others = rng.choice(n_objects - 1, ways - 1, replace=False)
        others = [int(k) + int(k >= target) for k in others]        # indices other than the target
        cands = [target] + others
        order = rng.permutation(ways)
        cands = [cands[int(k)] for k in order]
        target_pos = int(np.flatnonzero(order == 0)[0])
        scores = np.asarray(score(target, cands, rng), dtype=np.float64).reshape(-1)
        if scores.shape != (ways,):
            raise IosgError(f"the scorer gave {scores.size} scores for {ways} candidates", source=source)
        if np.isnan(scores).any():
            raise IosgError("the model's similarity scores are NaN (its weights or inputs hold NaN), so no accuracy "
                            "can be measured", source=source,
                            fix="use a checkpoint with finite weights (an earlier checkpoint, or train again "
                                "with a lower --lr)")
        targets[e] = target
        credits[e], tied = episode_credit(scores, target_pos)
        ties += tied
    lo, hi = object_bootstrap(targets, credits, resamples, seed)
    per_object = []
    for k in np.unique(targets):
        mine = targets == k
        per_object.append({"object": names[int(k)] if names is not None else int(k), "episodes": int(mine.sum()),
                           "accuracy": float(credits[mine].mean())})
    return NWayResult(accuracy=float(credits.mean()), ci95_low=lo, ci95_high=hi, episodes=episodes, ways=ways,
                      objects=n_objects, target_objects=len(per_object), ties=int(ties),
                      bootstrap_resamples=resamples, per_object=per_object)
