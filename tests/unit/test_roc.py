"""ROC analysis: curve, AUC, Youden's threshold (grasp iff p_c >= tau), the picture, and refusals."""

import json
import math

import cv2
import numpy as np
import pytest

from iosg_cli.errors import IosgError
from iosg_cli.evaluation.roc import (auc, load_scores, rates_at, require_grasps, roc_curve, roc_figure, roc_summary,
                                     youden_threshold)

# worked by hand: positives at 0.9, 0.8, 0.6, 0.55; negatives at 0.7, 0.5, 0.4, 0.3
SCORES = np.array([0.9, 0.8, 0.7, 0.6, 0.55, 0.5, 0.4, 0.3])
LABELS = np.array([1, 1, 0, 1, 1, 0, 0, 0])


def test_discrete_case_computed_by_hand():
    fpr, tpr, thr = roc_curve(SCORES, LABELS)
    assert thr[0] == np.inf and list(thr[1:]) == list(SCORES)
    assert list(fpr) == [0, 0, 0, 0.25, 0.25, 0.25, 0.5, 0.75, 1.0]
    assert list(tpr) == [0, 0.25, 0.5, 0.5, 0.75, 1.0, 1.0, 1.0, 1.0]
    assert auc(fpr, tpr) == pytest.approx(14 / 16)          # 14 of the 16 (positive, negative) pairs are ordered
    tau, j = youden_threshold(SCORES, LABELS)
    assert tau == 0.55 and j == pytest.approx(0.75)          # tpr 1, fpr 0.25
    at = rates_at(SCORES, LABELS, tau)                        # inclusive: the sample scoring exactly tau is grasped
    assert at == {"accuracy": 7 / 8, "tpr": 1.0, "fpr": 0.25}
    assert rates_at(SCORES, LABELS, np.nextafter(0.55, 1))["tpr"] == 0.75


def test_youden_ties_go_to_the_highest_threshold():
    labels = np.array([1, 1, 0, 1, 0, 1, 0, 0])               # J = 0.5 at 0.8, 0.6 and 0.5
    tau, j = youden_threshold(SCORES, labels)
    assert (tau, j) == (0.8, 0.5)


def test_tied_scores_give_the_mann_whitney_area():
    rng = np.random.default_rng(3)
    labels = rng.integers(0, 2, 300)
    scores = rng.integers(0, 6, 300) + labels                 # many ties
    pos, neg = scores[labels == 1], scores[labels == 0]
    pairs = (pos[:, None] > neg[None, :]).sum() + 0.5 * (pos[:, None] == neg[None, :]).sum()
    assert auc(*roc_curve(scores, labels)[:2]) == pytest.approx(pairs / (pos.size * neg.size), abs=1e-12)


def test_auc_of_perfect_random_inverted_and_constant_scores():
    rng = np.random.default_rng(0)
    labels = rng.integers(0, 2, 4000)
    perfect = labels + rng.uniform(0, 0.5, labels.size)
    assert auc(*roc_curve(perfect, labels)[:2]) == 1.0
    assert auc(*roc_curve(-perfect, labels)[:2]) == 0.0
    assert abs(auc(*roc_curve(rng.random(labels.size), labels)[:2]) - 0.5) < 0.03
    constant = np.full(labels.size, 0.7)                      # a degenerate model never scores well
    assert auc(*roc_curve(constant, labels)[:2]) == 0.5
    assert youden_threshold(constant, labels)[1] == 0.0


def test_youden_point_of_two_gaussians_is_the_analytic_midpoint():
    """Equal variances: J(t) = Phi(t) - Phi(t - d) peaks at t = d / 2 whatever the class sizes."""
    rng = np.random.default_rng(1)
    d = 2.0
    neg, pos = rng.normal(0.0, 1.0, 30000), rng.normal(d, 1.0, 10000)
    scores, labels = np.r_[neg, pos], np.r_[np.zeros(neg.size), np.ones(pos.size)]
    tau, j = youden_threshold(scores, labels)
    phi = lambda x: 0.5 * (1 + math.erf(x / math.sqrt(2)))      # noqa: E731
    assert tau == pytest.approx(d / 2, abs=0.15)
    assert j == pytest.approx(2 * phi(d / 2) - 1, abs=0.015)    # 0.683
    assert auc(*roc_curve(scores, labels)[:2]) == pytest.approx(phi(d / math.sqrt(2)), abs=0.005)   # 0.921


@pytest.mark.parametrize("scores, labels, words", [
    ([0.2, float("nan"), 0.4], [0, 1, 1], "NaN"),
    ([0.2, 0.3, 0.4], [1, 1, 1], "both successes and failures"),
    ([0.2], [1], "at least 2 samples"),
    ([0.2, 0.3], [0, 2], "labels must be 0"),
    ([0.2, 0.3, 0.4], [0, 1], "3 scores but 2 labels"),
])
def test_bad_scores_are_refused_with_a_clear_message(scores, labels, words, tmp_path):
    for call in (lambda: roc_curve(scores, labels, source="S"), lambda: youden_threshold(scores, labels),
                 lambda: roc_figure(scores, labels, tmp_path / "roc.png")):
        with pytest.raises(IosgError, match=words):
            call()
    assert not (tmp_path / "roc.png").exists()


def test_summary_counts_and_the_grasp_minimum():
    s = roc_summary(SCORES, LABELS, tau=0.75)
    assert (s["grasps"], s["successes"], s["tau"]) == (8, 4, 0.55)
    assert s["accuracy_at_model_tau"] == 6 / 8 and s["tpr_at_model_tau"] == 0.5
    require_grasps(1000, 1000)
    with pytest.raises(IosgError, match="999 recorded grasps.*at least 1000") as info:
        require_grasps(999, 1000, source="RUN")
    assert "--min-grasps" in str(info.value)


def test_roc_figure_draws_both_panels(tmp_path):
    rng = np.random.default_rng(2)
    labels = rng.integers(0, 2, 400)
    scores = np.clip(0.5 + 0.3 * (labels - 0.5) + rng.normal(0, 0.15, 400), 0, 1)
    path = roc_figure(scores, labels, tmp_path / "roc.png", tau=0.8, title="iosg")
    assert path == tmp_path / "roc.png" and 20_000 < path.stat().st_size < 1_000_000
    assert [p.name for p in tmp_path.iterdir()] == ["roc.png"]            # written atomically: no temporary left
    img = cv2.imread(str(path))
    assert img is not None and img.shape == (520, 1040, 3)
    assert (img < 250).any(axis=2).mean() > 0.03                          # not blank
    left, right = img[:, :520], img[:, 520:]
    is_blue = lambda im: ((im[..., 0] > 150) & (im[..., 2] < 100)).sum()       # noqa: E731 (BGR)
    is_green = lambda im: ((im[..., 1] > 120) & (im[..., 0] < 90) & (im[..., 2] < 90)).sum()   # noqa: E731
    is_red = lambda im: ((im[..., 2] > 180) & (im[..., 1] < 110) & (im[..., 0] < 110)).sum()   # noqa: E731
    assert is_blue(left) > 300                                  # the ROC curve
    assert is_green(right) > 100 and is_green(left) == 0         # grasped samples in the scatter only
    top, bottom = right[: 260], right[260:]
    assert is_green(top) > 10 * max(is_green(bottom), 1)        # grasped above, failed below
    assert is_red(bottom) > 100


def test_load_scores_from_json_and_npz(tmp_path):
    (tmp_path / "s.json").write_text(json.dumps({"scores": [0.1, 0.9], "labels": [0, 1]}))
    np.savez(tmp_path / "s.npz", scores=np.array([0.3, 0.2]), labels=np.array([1, 0]))
    s, y = load_scores(tmp_path / "s.json")
    assert list(s) == [0.1, 0.9] and list(y) == [0, 1]
    s, y = load_scores(tmp_path / "s.npz")
    assert list(s) == [0.3, 0.2] and list(y) == [1, 0]
    (tmp_path / "bad.json").write_text(json.dumps({"scores": [0.1]}))
    with pytest.raises(IosgError, match="no 'labels'"):
        load_scores(tmp_path / "bad.json")
    (tmp_path / "cut.npz").write_bytes((tmp_path / "s.npz").read_bytes()[:40])
    with pytest.raises(IosgError, match="cannot read the scores file") as info:
        load_scores(tmp_path / "cut.npz")
    assert "cut.npz" in str(info.value)


@pytest.mark.parametrize("scores, words", [
    ([0.2, 1.7, 0.4], "entry 2 of 3 is 1.7, not a finite number in [0, 1]"),
    ([-0.1, 0.5, 0.4], "entry 1 of 3 is -0.1, not a finite number in [0, 1]"),
    ([0.2, 0.5, float("nan")], "entry 3 of 3 is nan, not a finite number in [0, 1]"),
    ([0.2, float("inf"), 0.4], "entry 2 of 3 is inf, not a finite number in [0, 1]"),
    ([0.2, True, 0.4], "entry 2 of 3 is True, not a finite number in [0, 1]"),
])
def test_load_scores_refuses_a_score_that_is_not_a_confidence(scores, words, tmp_path):
    path = tmp_path / "s.json"
    path.write_text(json.dumps({"scores": scores, "labels": [0, 1, 0]}))
    with pytest.raises(IosgError) as err:
        load_scores(path)
    assert err.value.source == str(path) and err.value.field == "scores" and words in err.value.message
    assert "from 0 to 1" in err.value.fix
    np.savez(tmp_path / "s.npz", scores=np.array([0.0, 1.0, 3.5]), labels=np.array([0, 1, 0]))
    with pytest.raises(IosgError, match=r"entry 3 of 3 is 3\.5, not a finite number in \[0, 1\]"):
        load_scores(tmp_path / "s.npz")
    ends = tmp_path / "ends.json"
    ends.write_text(json.dumps({"scores": [0, 1.0], "labels": [0, 1]}))        # the ends of [0, 1] are scores
    assert list(load_scores(ends)[0]) == [0.0, 1.0]
