"""ROC analysis of a grasp-confidence score: curve, AUC, Youden's threshold, and one picture.

Decision rule everywhere: grasp iff p_c >= tau (the threshold is inclusive).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from iosg_cli.errors import IosgError


def _checked(scores, labels, source: str | None) -> tuple[np.ndarray, np.ndarray]:
    scores = np.asarray(scores, dtype=np.float64).ravel()
    labels = np.asarray(labels).ravel()
    if scores.shape != labels.shape:
        raise IosgError(f"{scores.size} scores but {labels.size} labels", source=source,
                        fix="give one score per labelled grasp")
    if scores.size < 2:
        raise IosgError(f"ROC analysis needs at least 2 samples, got {scores.size}", source=source,
                        fix="record more grasps")
    if not np.isfinite(scores).all():
        bad = int((~np.isfinite(scores)).sum())
        raise IosgError(f"{bad} of {scores.size} scores are NaN or infinite (a diverged model)", source=source,
                        fix="score with a model that gives finite confidences")
    if not np.isin(labels, (0, 1)).all():
        raise IosgError("labels must be 0 (failed) or 1 (target grasped)", source=source, field="labels",
                        fix="give binary grasp labels")
    labels = labels.astype(np.int64)
    positives = int(labels.sum())
    if positives == 0 or positives == labels.size:
        raise IosgError(f"all {labels.size} grasps have label {labels[0]}: ROC needs both successes and failures",
                        source=source, fix="record grasps with both outcomes")
    return scores, labels


def roc_curve(scores, labels, source: str | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(fpr, tpr, thresholds): point k is the rule "grasp iff score >= thresholds[k]".

    Thresholds are the distinct scores in decreasing order after a leading +inf (the
    point (0, 0)); the last point is (1, 1). Tied scores make one diagonal step.
    """
    scores, labels = _checked(scores, labels, source)
    order = np.argsort(-scores, kind="mergesort")
    s, y = scores[order], labels[order]
    last_of_value = np.r_[np.nonzero(np.diff(s))[0], s.size - 1]
    tp = np.cumsum(y)[last_of_value]
    fp = (last_of_value + 1) - tp
    n_pos, n_neg = int(y.sum()), int(y.size - y.sum())
    fpr = np.r_[0.0, fp / n_neg]
    tpr = np.r_[0.0, tp / n_pos]
    return fpr, tpr, np.r_[np.inf, s[last_of_value]]


def auc(fpr, tpr) -> float:
    """Area under the ROC curve by the trapezoid rule (a constant score gives 0.5)."""
    fpr, tpr = np.asarray(fpr, dtype=np.float64), np.asarray(tpr, dtype=np.float64)
    if fpr.size < 2 or not (np.isfinite(fpr).all() and np.isfinite(tpr).all()):
        raise ValueError("auc needs at least two finite ROC points")
    return float(np.sum(np.diff(fpr) * (tpr[1:] + tpr[:-1]) / 2.0))


def youden_threshold(scores, labels, source: str | None = None) -> tuple[float, float]:
    """(tau, J): the sample score maximising J = tpr - fpr for "grasp iff score >= tau".

    Ties in J go to the highest such score (fewest grasps).
    """
    fpr, tpr, thr = roc_curve(scores, labels, source)
    j = (tpr - fpr)[1:]                                # the +inf point grasps nothing: J = 0, never chosen
    k = int(np.argmax(j))
    return float(thr[1:][k]), float(j[k])


def roc_summary(scores, labels, tau: float | None = None, source: str | None = None) -> dict:
    """AUC, Youden tau and J, counts, and accuracy / rates at the Youden tau (and at ``tau`` if given)."""
    fpr, tpr, _ = roc_curve(scores, labels, source)
    s, y = _checked(scores, labels, source)
    tau_j, j = youden_threshold(s, y, source)
    out = {"grasps": int(y.size), "successes": int(y.sum()), "auc": auc(fpr, tpr), "tau": tau_j, "youden_j": j,
           **{f"{k}_at_tau": v for k, v in rates_at(s, y, tau_j).items()}}
    if tau is not None:
        out["model_tau"] = float(tau)
        out.update({f"{k}_at_model_tau": v for k, v in rates_at(s, y, tau).items()})
    return out


def rates_at(scores: np.ndarray, labels: np.ndarray, tau: float) -> dict:
    grasp = np.asarray(scores) >= tau
    y = np.asarray(labels).astype(bool)
    return {"accuracy": float((grasp == y).mean()), "tpr": float(grasp[y].mean()) if y.any() else 0.0,
            "fpr": float(grasp[~y].mean()) if (~y).any() else 0.0}


def roc_figure(scores, labels, path: str | Path, tau: float | None = None, title: str = "",
               source: str | None = None) -> Path:
    """One PNG (1040 x 520 pixels): the ROC curve (AUC, Youden point marked) beside the score / label scatter
    (tau as a line).

    ``tau`` (e.g. a model's stored threshold) is drawn as a second line, and its point on the curve, when given.
    """
    from iosg_cli.charts import new_figure, write_figure

    s, y = _checked(scores, labels, source)
    fpr, tpr, _ = roc_curve(s, y, source)
    area = auc(fpr, tpr)
    tau_j, j = youden_threshold(s, y, source)
    blue, red, orange, green, grey = "#2060c8", "#d62728", "#ff7f0e", "#2ca02c", "0.6"
    fig = new_figure((1040, 520))
    roc, scatter = fig.subplots(1, 2)

    roc.plot([0, 1], [0, 1], color=grey, linestyle="--", linewidth=1, label="chance (AUC 0.5)")
    roc.plot(fpr, tpr, color=blue, linewidth=2, label=f"ROC, AUC {area:.3f}")
    k = 1 + int(np.argmax((tpr - fpr)[1:]))            # the point youden_threshold picks
    roc.plot([fpr[k]], [tpr[k]], "o", markersize=9, markerfacecolor="none", markeredgecolor=red, markeredgewidth=2,
             label=f"Youden tau {tau_j:.3f} (J {j:.3f})")
    if tau is not None:
        at = rates_at(s, y, tau)
        roc.plot([at["fpr"]], [at["tpr"]], "s", markersize=8, markerfacecolor="none", markeredgecolor=orange,
                 markeredgewidth=2, label=f"model tau {tau:.3f}")
    roc.set_xlim(-0.01, 1.01)
    roc.set_ylim(-0.01, 1.01)
    roc.set_aspect("equal")
    roc.set_xlabel("false positive rate (failed grasps attempted)")
    roc.set_ylabel("true positive rate (successful grasps attempted)")
    roc.set_title(f"ROC: {y.size} grasps, {int(y.sum())} successes", fontsize=10)
    roc.grid(alpha=0.3)
    roc.legend(loc="lower right", fontsize=8)

    lo, hi = min(0.0, float(s.min())), max(1.0, float(s.max()))
    row = np.where(y == 1, 1.0, 0.0) + np.random.default_rng(0).uniform(-0.25, 0.25, y.size)
    scatter.scatter(s[y == 1], row[y == 1], s=10, color=green, alpha=0.8, linewidths=0,
                    label=f"grasped ({int(y.sum())})")
    scatter.scatter(s[y == 0], row[y == 0], s=10, color=red, alpha=0.8, linewidths=0,
                    label=f"failed ({int(y.size - y.sum())})")
    scatter.axvline(tau_j, color=red, linewidth=1.2, label=f"Youden tau {tau_j:.3f}")
    if tau is not None:
        scatter.axvline(tau, color=orange, linewidth=1.2, linestyle="--", label=f"model tau {tau:.3f}")
    scatter.set_xlim(lo - 0.01 * (hi - lo), hi + 0.01 * (hi - lo))
    scatter.set_ylim(-0.5, 1.5)
    scatter.set_yticks([0, 1], ["failed", "grasped"])
    scatter.set_xlabel("grasp confidence p_c (grasp iff p_c >= tau)")
    scatter.set_title(f"score by outcome{(' - ' + title) if title else ''}", fontsize=10)
    scatter.grid(alpha=0.3, axis="x")
    scatter.legend(loc="center", bbox_to_anchor=(0.5, 0.5), fontsize=8, framealpha=0.9)
    fig.set_layout_engine("constrained")
    return write_figure(fig, path)


def require_grasps(n: int, minimum: int, source: str | None = None) -> None:
    """Choosing tau by ROC is refused over fewer than ``minimum`` recorded grasps."""
    if n < minimum:
        raise IosgError(f"{n} recorded grasps; choosing tau by ROC needs at least {minimum}", source=source,
                        fix="record more grasps (IOSG chose tau over at least 1000), or lower --min-grasps")


def load_scores(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """(scores, labels) from an .npz (arrays ``scores``, ``labels``) or a JSON object with those two lists."""
    import json
    import zipfile

    path = Path(path)
    fix = "give an .npz with arrays 'scores' and 'labels', or a JSON object {\"scores\": [...], \"labels\": [...]}"
    if not path.is_file():
        raise IosgError("the scores file does not exist", source=str(path), fix=fix)
    try:
        if path.suffix == ".json":
            data = json.loads(path.read_text())
            if not isinstance(data, dict):
                raise IosgError("the JSON file is not an object", source=str(path), fix=fix)
            data = {k: data[k] for k in ("scores", "labels") if k in data}
        else:
            with np.load(path, allow_pickle=False) as npz:
                data = {k: npz[k] for k in ("scores", "labels") if k in npz.files}
    except IosgError:
        raise
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, UnicodeDecodeError) as exc:
        raise IosgError(f"cannot read the scores file ({type(exc).__name__}: {exc})", source=str(path),
                        fix=fix) from None
    for key in ("scores", "labels"):
        if key not in data:
            raise IosgError(f"no {key!r} in the scores file", source=str(path), field=key, fix=fix)
    try:
        scores = np.asarray(data["scores"], dtype=np.float64).ravel()
        labels = np.asarray(data["labels"], dtype=np.float64).ravel()
    except (TypeError, ValueError, OverflowError):
        raise IosgError("scores and labels must be lists of numbers", source=str(path), fix=fix) from None
    _check_probabilities(data["scores"], scores, str(path))
    if not np.isin(labels, (0, 1)).all():
        raise IosgError("labels must be 0 or 1", source=str(path), field="labels", fix=fix)
    return scores, labels.astype(np.int64)


def _check_probabilities(raw, scores: np.ndarray, source: str) -> None:
    """Refuse a score that is not a finite number in [0, 1] (a grasp confidence; true / false is not one), naming
    its entry."""
    entries = np.asarray(raw, dtype=object).ravel().tolist()
    wrong = [isinstance(v, (bool, np.bool_)) or not (np.isfinite(s) and 0.0 <= s <= 1.0)
             for v, s in zip(entries, scores.tolist())]
    if any(wrong):
        k = wrong.index(True)
        raise IosgError(f"entry {k + 1} of {len(entries)} is {entries[k]!r}, not a finite number in [0, 1]",
                        source=source, field="scores",
                        fix="give grasp confidences p_c from 0 to 1 (a model's sigmoid output), with no NaN, "
                            "Infinity or true / false")


def roc_analysis(data=None, scores=None, model: str | None = None, up_to_iteration: int | None = None,
                 min_grasps: int = 1000, variant: str | None = None) -> dict:
    """ROC of a coordinator on a run's recorded grasps (``data`` + ``model``) or of given ``scores``.

    ``model`` is a coordinator checkpoint, or a bundle (run folder, checkpoint folder, zoo:NAME) whose
    ``variant`` coordinator is scored (default f_a's coordinator/).

    Returns {summary, values, labels, model_tau, variant, source}; fewer than ``min_grasps`` grasps is an error.
    """
    model_tau, scored = None, None
    if data is not None:
        from iosg_cli.models.coordinator import load_coordinator
        from iosg_cli.train.classifiers import score_samples
        from iosg_cli.train.coordinator_data import data_folder, load_samples

        net = load_coordinator(model, variant)
        source = str(data_folder(data))
        samples = load_samples(data, up_to_iteration)
        labels = samples["labels"]
        values = score_samples(net, samples, source=source)
        model_tau, scored = net.config.tau, net.config.variant
    else:
        source = str(scores)
        values, labels = load_scores(scores)
    require_grasps(len(labels), min_grasps, source=source)
    summary = roc_summary(values, labels, tau=model_tau, source=source)
    return {"summary": summary, "values": values, "labels": labels, "model_tau": model_tau, "variant": scored,
            "source": source}
