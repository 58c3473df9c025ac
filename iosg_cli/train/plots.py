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
