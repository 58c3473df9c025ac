"""Training-curve pictures (matplotlib: labelled axes, ticks and legends; written atomically as PNG)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from iosg_cli.charts import new_figure, note, number, trailing_mean, write_figure

LOSS_WINDOW = 50           # DQN losses: mean over the last 50 logged values
LOSS_NAMES = {"loss": "TD loss", "label_loss": "label loss", "margin_loss": "margin loss",
              "scan_loss": "scan loss", "coordinator_loss": "coordinator loss (BCE)"}
VALIDATION_NAMES = {"grasp_auc": "grasp AUC", "top1_success": "top-1 success",
                    "top1_success_graspable": "top-1 success (graspable scenes)",
                    "top1_on_target": "top-1 on target"}
STAGE_COLOUR = "0.45"


def _legend(ax) -> None:
    """The legend to the right of the panel, where it never hides a curve."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False, borderaxespad=0.0)


def training_curve(history: list[dict], path: str | Path, size=(900, 500)) -> Path:
    """Loss (and its terms) against step, validation accuracy on the right axis; ``size`` in pixels."""
    fig = new_figure(size)
    ax = fig.add_subplot(1, 1, 1)
    ax.set_xlabel("training step (optimiser updates)")
    ax.set_ylabel("loss")
    ax.grid(alpha=0.3)
    history = [r for r in history if isinstance(r, dict) and np.isfinite(number(r.get("step")))]
    steps_all = np.array([number(r["step"]) for r in history])
    loss_all = np.array([number(r.get("loss")) for r in history])
    ok = np.isfinite(loss_all)                                  # a diverged step is not drawn
    steps, loss = steps_all[ok], loss_all[ok]
    k = max(1, len(loss) // 50)
    mean_of = f"mean of last {k} steps" if k > 1 else "per step"
    ax.set_title(f"training loss ({mean_of}) and validation accuracy", fontsize=10)
    if len(loss) == 0:
        note(ax, "no finite loss recorded yet")
    else:
        if k > 1:
            ax.plot(steps, loss, color="tab:red", alpha=0.2, linewidth=0.8, label="loss, per step")
        ax.plot(steps, trailing_mean(loss, k), color="tab:red", linewidth=1.8, label=f"loss, {mean_of}")
        keys = dict.fromkeys(key for r in history for key in r if key not in ("step", "loss", "val"))
        terms = [key for key in keys if any(np.isfinite(number(r.get(key))) for r in history)]
        for key, colour in zip(terms if len(terms) > 1 else [], ("tab:purple", "tab:orange", "tab:brown",
                                                                  "tab:pink", "tab:olive")):
            values = np.array([number(r.get(key)) for r in history])
            good = np.isfinite(values)
            ax.plot(steps_all[good], trailing_mean(values[good], k), color=colour, linewidth=1.0, linestyle="--",
                    label=f"{key} term, {mean_of}")
    vals = [(number(r["step"]), number(r["val"])) for r in history if "val" in r and np.isfinite(number(r["val"]))]
    right = ax.twinx()
    right.set_ylim(0.0, 1.02)
    right.set_ylabel("validation accuracy (fraction of episodes)")
    if vals:
        right.plot(*zip(*vals), color="tab:green", marker="o", markersize=4, linewidth=1.5,
                   label="validation N-way accuracy")
    handles, labels = ax.get_legend_handles_labels()
    h2, l2 = right.get_legend_handles_labels()
    if handles or h2:
        ax.legend(handles + h2, labels + l2, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2, fontsize=8,
                  frameon=False)
    fig.set_layout_engine("constrained")
    return write_figure(fig, path)


def _stage_starts(its: np.ndarray, stages: list[str]) -> list[tuple[float, str]]:
    """(first iteration, name) of each training stage, in the order they ran."""
    starts: list[tuple[float, str]] = []
    for it, name in zip(its, stages):
        if not starts or name != starts[-1][1]:
            starts.append((float(it), name))
    return starts


def _mark_stages(ax, starts: list[tuple[float, str]], names: bool) -> None:
    from matplotlib.transforms import blended_transform_factory

    for k, (it, name) in enumerate(starts):
        if k > 0:
            ax.axvline(it, color=STAGE_COLOUR, linestyle=":", linewidth=1.2)
        if names and name:
            ax.text(it, 1.01, f" {name}", transform=blended_transform_factory(ax.transData, ax.transAxes),
                    ha="left", va="bottom", fontsize=8, color=STAGE_COLOUR, clip_on=False)


def _loss_columns(rows: list[dict]) -> list[str]:
    keys: dict[str, None] = {}
    for row in rows:
        keys.update(dict.fromkeys(row))
    extra = sorted(k for k in keys if k.endswith("_loss") and k not in LOSS_NAMES)
    return [k for k in LOSS_NAMES if k in keys] + extra


def dqn_curves(rows: list[dict], path: str | Path, window: int = 200, size=None, *,
               validation: list[dict] | None = None) -> Path:
    """DQN training (the rows of RUN/log.csv): target-grasp success over the last ``window`` grasps, coordinator
    accuracy and exploration epsilon; every loss column present (TD, label, margin, coordinator loss); and, with
    ``validation`` (rows with "iteration" and any of grasp_auc, top1_success, top1_success_graspable,
    top1_on_target), the validation Q-map metrics. Training stages are dotted vertical lines with their names.
    ``size`` is (width, height) in pixels; None picks one from the number of panels. Missing or NaN values are
    skipped."""
    window = max(int(window), 1)
    rows = [r for r in rows if np.isfinite(number(r.get("iteration")))]
    panels = 2 + (validation is not None) if rows else 1
    fig = new_figure(size or (1000, 110 + 260 * panels))
    axes = fig.subplots(panels, 1, sharex=True, squeeze=False)[:, 0]
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("training iteration (one motion each)")
    if not rows:
        fig.suptitle("DQN training", fontsize=11)
        axes[0].set_ylabel("fraction")
        note(axes[0], "no iterations logged yet")
        fig.set_layout_engine("constrained")
        return write_figure(fig, path)

    its = np.array([number(r["iteration"]) for r in rows])
    starts = _stage_starts(its, [str(r.get("stage", "")) for r in rows])
    grasps = [r for r in rows if r.get("primitive") == "grasp" and np.isfinite(number(r.get("grasp_target")))]
    fig.suptitle(f"DQN training: {int(its.max())} iterations, {len(grasps)} grasps, {len(starts)} stage"
                 f"{'s' * (len(starts) != 1)}", fontsize=11)

    ax = axes[0]
    ax.set_ylabel("fraction")
    ax.set_ylim(-0.02, 1.02)
    if grasps:
        g_it = np.array([number(r["iteration"]) for r in grasps])
        g_ok = np.array([float(number(r["grasp_target"]) > 0) for r in grasps])
        ax.plot(g_it, trailing_mean(g_ok, window), color="tab:red", linewidth=1.8,
                label=f"target-grasp success,\nlast {window} grasps")
    coord = [r for r in grasps if np.isfinite(number(r.get("p_c")))]
    if coord:
        c_it = np.array([number(r["iteration"]) for r in coord])
        c_ok = np.array([float((number(r["p_c"]) >= 0.5) == (number(r["grasp_target"]) > 0)) for r in coord])
        ax.plot(c_it, trailing_mean(c_ok, window), color="tab:green", linewidth=1.5,
                label=f"coordinator accuracy (p_c >= 0.5),\nlast {window} scored grasps")
    eps = np.array([number(r.get("epsilon")) for r in rows])
    if np.isfinite(eps).any():
        good = np.isfinite(eps)
        ax.plot(its[good], eps[good], color="0.55", linestyle="--", linewidth=1.0, label="exploration epsilon")
    if not ax.lines:
        note(ax, "no grasps logged yet")
    _mark_stages(ax, starts, names=True)
    _legend(ax)

    ax = axes[1]
    drawn = []
    for key, colour in zip(_loss_columns(rows), ("tab:blue", "tab:orange", "tab:purple", "tab:green",
                                                 "tab:brown", "tab:pink", "tab:olive", "tab:cyan")):
        values = np.array([number(r.get(key)) for r in rows])
        good = np.isfinite(values)
        if not good.any():
            continue
        name = LOSS_NAMES.get(key, key.replace("_", " "))
        ax.plot(its[good], trailing_mean(values[good], LOSS_WINDOW), color=colour, linewidth=1.4,
                label=f"{name},\nmean of last {LOSS_WINDOW} logged")
        drawn.append(values[good])
    ax.set_title("losses", fontsize=9, loc="left")
    if drawn:
        allv = np.concatenate(drawn)
        positive = allv[allv > 0]
        if len(positive) == len(allv) and positive.max() / positive.min() > 50:
            ax.set_yscale("log")
            ax.set_ylabel("loss (log scale)")
        else:
            ax.set_ylabel("loss")
    else:
        ax.set_ylabel("loss")
        note(ax, "no finite loss logged yet")
    _mark_stages(ax, starts, names=False)
    _legend(ax)

    if validation is not None:
        ax = axes[2]
        ax.set_title("validation Q-map metrics", fontsize=9, loc="left")
        ax.set_ylabel("fraction / AUC")
        ax.set_ylim(-0.02, 1.02)
        val = [r for r in validation if np.isfinite(number(r.get("iteration")))]
        v_it = np.array([number(r["iteration"]) for r in val])
        for key, colour in zip(VALIDATION_NAMES, ("tab:blue", "tab:red", "tab:orange", "tab:green")):
            values = np.array([number(r.get(key)) for r in val])
            good = np.isfinite(values)
            if good.any():
                ax.plot(v_it[good], values[good], color=colour, marker="o", markersize=4, linewidth=1.3,
                        label=VALIDATION_NAMES[key])
        if not ax.lines:
            note(ax, "no validation results yet")
        _mark_stages(ax, starts, names=False)
        _legend(ax)
    axes[0].set_xlim(left=min(float(its.min()), 0.0))
    fig.set_layout_engine("constrained")
    return write_figure(fig, path)
