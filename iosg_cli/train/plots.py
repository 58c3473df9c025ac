"""Training-curve pictures (OpenCV drawing, no plotting library needed)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from iosg_cli.fileio import write_png


def training_curve(history: list[dict], path: str | Path, size=(640, 360)) -> Path:
    """Loss (and validation accuracy, right axis) against step."""
    import cv2

    w, h = size
    img = np.full((h, w, 3), 255, np.uint8)
    pad = 40
    history = [r for r in history if np.isfinite(r.get("loss", np.nan))]    # a diverged step is not drawn
    steps = np.array([r["step"] for r in history], dtype=float)
    loss = np.array([r["loss"] for r in history], dtype=float)
    if len(steps) == 0:
        return write_png(path, img)

    def xy(s, v, lo, hi):
        x = pad + (s - steps.min()) / max(steps.max() - steps.min(), 1) * (w - 2 * pad)
        y = h - pad - (v - lo) / max(hi - lo, 1e-9) * (h - 2 * pad)
        return int(x), int(y)

    k = max(1, len(loss) // 200)
    smooth = np.convolve(loss, np.ones(k) / k, mode="same")
    lo, hi = float(smooth.min()), float(smooth.max())
    pts = [xy(s, v, lo, hi) for s, v in zip(steps, smooth)]
    cv2.polylines(img, [np.array(pts, np.int32)], False, (200, 60, 60), 2)
    vals = [(r["step"], r["val"]) for r in history if "val" in r]
    if vals:
        vpts = [xy(s, v, 0.0, 1.0) for s, v in vals]
        cv2.polylines(img, [np.array(vpts, np.int32)], False, (40, 140, 40), 2)
        for p in vpts:
            cv2.circle(img, p, 3, (40, 140, 40), -1)
    cv2.rectangle(img, (pad, pad), (w - pad, h - pad), (0, 0, 0), 1)
    cv2.putText(img, f"loss {lo:.2f}-{hi:.2f} (red), validation accuracy 0-1 (green)", (pad, 25),
                cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(img, f"step {int(steps.min())}-{int(steps.max())}", (pad, h - 12), cv2.FONT_HERSHEY_SIMPLEX, 0.45,
                (0, 0, 0), 1, cv2.LINE_AA)
    return write_png(path, cv2.cvtColor(img, cv2.COLOR_BGR2RGB))


def _smooth(values: np.ndarray, window: int) -> np.ndarray:
    """Mean over the last ``window`` values at each point (fewer at the start)."""
    if len(values) == 0:
        return values
    c = np.cumsum(np.insert(values.astype(float), 0, 0.0))
    idx = np.arange(1, len(values) + 1)
    lo = np.maximum(idx - window, 0)
    return (c[idx] - c[lo]) / (idx - lo)


def dqn_curves(rows: list[dict], path: str | Path, window: int = 200, size=(720, 400)) -> Path:
    """DQN training: target-grasp success over the last ``window`` grasps, coordinator accuracy, TD loss."""
    import cv2

    w, h = size
    img = np.full((h, w, 3), 255, np.uint8)
    pad = 45
    cv2.rectangle(img, (pad, pad // 2), (w - pad, h - pad), (200, 200, 200), 1)
    its = np.array([float(r["iteration"]) for r in rows]) if rows else np.zeros(0)
    if len(its) == 0:
        return write_png(path, img)
    x0, x1 = its.min(), max(its.max(), its.min() + 1)

    def px(it, v):
        return (int(pad + (it - x0) / (x1 - x0) * (w - 2 * pad)), int(h - pad - v * (h - 1.5 * pad)))

    def line(xs, ys, color):
        pts = [px(a, b) for a, b in zip(xs, ys) if np.isfinite(b)]
        for a, b in zip(pts[:-1], pts[1:]):
            cv2.line(img, a, b, color, 2, cv2.LINE_AA)

    grasps = [r for r in rows if r["primitive"] == "grasp"]
    if grasps:
        g_it = np.array([float(r["iteration"]) for r in grasps])
        g_ok = np.array([float(r["grasp_target"]) for r in grasps])
        line(g_it, _smooth(g_ok, window), (200, 60, 40))
    coord = [r for r in grasps if r.get("p_c") not in ("", "nan", None) and np.isfinite(float(r["p_c"]))]
    if coord:
        c_it = np.array([float(r["iteration"]) for r in coord])
        c_ok = np.array([float((float(r["p_c"]) >= 0.5) == (float(r["grasp_target"]) > 0)) for r in coord])
        line(c_it, _smooth(c_ok, window), (40, 140, 40))
    loss = np.array([float(r["loss"]) if r["loss"] not in ("", None) else np.nan for r in rows])
    finite = loss[np.isfinite(loss)]
    if len(finite):
        top = float(np.percentile(finite, 99)) or 1.0
        line(its, np.clip(_smooth(np.nan_to_num(loss, nan=0.0), 50) / top, 0, 1), (150, 150, 150))
    for k, v in enumerate((0.0, 0.5, 1.0)):
        cv2.putText(img, f"{v:.1f}", (5, px(x0, v)[1] + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (80, 80, 80), 1)
    cv2.putText(img, f"iteration {int(x0)}..{int(its.max())}", (pad, h - 12), cv2.FONT_HERSHEY_SIMPLEX, 0.45,
                (60, 60, 60), 1)
    legend = [("target grasped (last %d grasps)" % window, (200, 60, 40)),
              ("coordinator accuracy (last %d)" % window, (40, 140, 40)), ("TD loss (scaled)", (150, 150, 150))]
    for k, (text, color) in enumerate(legend):
        cv2.putText(img, text, (pad + 10, pad + 5 + 16 * k), cv2.FONT_HERSHEY_SIMPLEX, 0.45, color, 1)
    return write_png(path, img)
