"""N-way 1-shot scoring: perfect, constant, random and position-biased scorers, ties, NaN, object bootstrap."""

import numpy as np
import pytest

from iosg_cli.errors import IosgError
from iosg_cli.train.nway import episode_credit, object_bootstrap, run_episodes

N_OBJECTS, WAYS, EPISODES = 30, 5, 3000


def perfect(target, cands, rng):
    return np.array([1.0 if c == target else 0.0 for c in cands])


def constant(target, cands, rng):
    return np.full(len(cands), 0.5)


def random_scores(target, cands, rng):
    return rng.random(len(cands))


def first_candidate(target, cands, rng):
    """Always prefers whatever is shown first: the old evaluation put the target there."""
    return np.linspace(1.0, 0.0, len(cands))


def test_a_perfect_scorer_gets_one_and_a_degenerate_interval():
    r = run_episodes(perfect, N_OBJECTS, WAYS, EPISODES, seed=0)
    assert r.accuracy == 1.0 and r.ci95_low == 1.0 and r.ci95_high == 1.0 and r.ties == 0


def test_a_constant_scorer_gets_exactly_one_in_n_since_ties_are_split():
    for ways in (2, 5, 10):
        r = run_episodes(constant, N_OBJECTS, ways, 500, seed=1)
        assert r.accuracy == pytest.approx(1 / ways, abs=1e-12)
        assert r.ties == 500


@pytest.mark.parametrize("scorer", [random_scores, first_candidate])
def test_random_and_position_biased_scorers_get_about_one_in_n(scorer):
    r = run_episodes(scorer, N_OBJECTS, WAYS, EPISODES, seed=2)
    # binomial sd at p = 0.2, n = 3000 is 0.0073; 4 sd
    assert abs(r.accuracy - 1 / WAYS) < 0.03, r.accuracy
    assert r.ci95_low < 1 / WAYS < r.ci95_high


def test_ties_never_favour_the_target():
    assert episode_credit(np.array([0.9, 0.9, 0.1]), 0) == (0.5, True)
    assert episode_credit(np.array([0.9, 0.9, 0.9]), 2) == (pytest.approx(1 / 3), True)
    assert episode_credit(np.array([0.9, 0.95, 0.1]), 0) == (0.0, False)
    assert episode_credit(np.array([0.2, 0.95, 0.1]), 1) == (1.0, False)

    def tie_with_one_other(target, cands, rng):       # target and one other share the top score
        other = next(c for c in cands if c != target)
        return np.array([1.0 if c in (target, other) else 0.0 for c in cands])

    assert run_episodes(tie_with_one_other, N_OBJECTS, WAYS, 400, seed=3).accuracy == pytest.approx(0.5)


@pytest.mark.parametrize("bad", [np.nan, -np.nan])
def test_nan_scores_are_refused_with_a_clear_message(bad):
    def nan_scorer(target, cands, rng):
        s = perfect(target, cands, rng)
        s[-1] = bad
        return s

    with pytest.raises(IosgError, match="NaN") as info:
        run_episodes(nan_scorer, N_OBJECTS, WAYS, 50, seed=0, source="my-model")
    assert "my-model" in str(info.value) and "fix:" in str(info.value)


def test_too_few_objects_or_a_wrong_score_count_is_refused():
    with pytest.raises(IosgError, match="at least 5 objects"):
        run_episodes(perfect, 4, 5, 10, seed=0)
    with pytest.raises(IosgError, match="2 scores for 5 candidates"):
        run_episodes(lambda t, c, r: np.zeros(2), N_OBJECTS, 5, 10, seed=0)


def test_candidates_are_shuffled_and_distinct():
    positions, seen = [], []

    def record(target, cands, rng):
        assert len(set(cands)) == len(cands) and target in cands
        positions.append(cands.index(target))
        seen.extend(cands)
        return perfect(target, cands, rng)

    run_episodes(record, 8, 4, 800, seed=4)
    counts = np.bincount(positions, minlength=4)
    assert counts.min() > 150, counts              # the target sits in every position about equally often
    assert set(seen) == set(range(8))


def test_the_interval_comes_from_objects_not_episodes():
    # 8 objects, the scorer is perfect on 4 of them and random on the others: the accuracy depends mostly on
    # which objects were drawn, so the object bootstrap must be far wider than the episode-binomial interval.
    def half_good(target, cands, rng):
        return perfect(target, cands, rng) if target < 4 else rng.random(len(cands))

    r = run_episodes(half_good, 8, 5, 1000, seed=5)
    assert 0.5 < r.accuracy < 0.7
    binomial_half = 1.96 * np.sqrt(r.accuracy * (1 - r.accuracy) / r.episodes)     # about 0.03
    assert r.ci95_high - r.ci95_low > 6 * binomial_half, (r.ci95_low, r.ci95_high)
    assert r.ci95_low < r.accuracy < r.ci95_high
    assert r.target_objects == 8 and sum(p["episodes"] for p in r.per_object) == 1000
    # every object equally good: per-object accuracies equal, the interval collapses
    lo, hi = object_bootstrap(np.repeat(np.arange(8), 10), np.tile([1.0] * 7 + [0.0] * 3, 8))
    assert lo == hi == pytest.approx(0.7)
    # the same seed gives the same numbers
    assert run_episodes(half_good, 8, 5, 1000, seed=5).to_dict() == r.to_dict()
