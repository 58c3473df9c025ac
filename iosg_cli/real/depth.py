"""Depth frames from real sensors: missing measurements (NaN, zeros, inf) filled where the holes are small,
the frame refused where they are large."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from iosg_cli.real.drivers import CameraError


@dataclass
class DepthRepair:
    """What was done to a frame's depth: holes found and filled (fractions of the image)."""

    invalid: float = 0.0
    largest_hole: float = 0.0
    filled_pixels: int = 0
    holes: int = 0

    def to_dict(self) -> dict:
        return {"invalid": round(self.invalid, 6), "largest_hole": round(self.largest_hole, 6),
                "filled_pixels": int(self.filled_pixels), "holes": int(self.holes)}


def repair_depth(depth: np.ndarray, max_hole_area: float, max_invalid: float, source: str = "camera",
                 region: np.ndarray | None = None, max_region_invalid: float = 1.0) -> tuple[np.ndarray, DepthRepair]:
    """Fill the small holes of a z-depth image (metres) by inpainting; refuse it (``CameraError``) when too much is
    missing: more than ``max_invalid`` of the image, any single hole over ``max_hole_area`` of it that touches
    ``region`` (the pixels that see the workspace; the whole image when None), or more than ``max_region_invalid``
    of ``region``. Holes outside ``region`` are filled too but never refuse the frame."""
    import cv2

    depth = np.asarray(depth)
    if depth.ndim != 2 or depth.size == 0:
        raise CameraError(f"the depth frame has shape {depth.shape}", source=source,
                          fix="the camera must give a 2-D depth image aligned to the colour image")
    depth = depth.astype(np.float32)
    invalid = ~(np.isfinite(depth) & (depth > 0))
    total = depth.size
    report = DepthRepair(invalid=float(invalid.sum()) / total)
    if not invalid.any():
        return depth, report
    if invalid.all():
        raise CameraError("the depth frame has no valid pixel (all NaN, zero or inf)", source=source,
                          fix="check that the depth stream is on, the lens is clear and the scene is in range")
    if report.invalid > max_invalid:
        raise CameraError(f"{100 * report.invalid:.1f} % of the depth frame is missing (limit "
                          f"{100 * max_invalid:.1f} %)", source=source,
                          fix="check lighting, reflective or black surfaces and the depth range; or raise "
                              "depth.max_invalid in the calibration")
    inside = np.ones_like(invalid) if region is None else np.asarray(region, bool)
    if region is not None and inside.any():
        share = float((invalid & inside).sum()) / float(inside.sum())
        if share > max_region_invalid:
            raise CameraError(f"{100 * share:.1f} % of the depth that sees the workspace is missing (limit "
                              f"{100 * max_region_invalid:.1f} %)", source=source,
                              fix="check the scene for reflective or black objects and the camera's range; or raise "
                                  "depth.max_workspace_invalid in the calibration")
    n, labels, stats, _ = cv2.connectedComponentsWithStats(invalid.astype(np.uint8), connectivity=8)
    report.holes = n - 1
    areas = stats[1:, cv2.CC_STAT_AREA].astype(np.float64) / total
    touching = np.zeros(n, bool)
    touching[np.unique(labels[invalid & inside])] = True
    touching[0] = False
    big = [k for k in range(1, n) if touching[k] and areas[k - 1] > max_hole_area]
    report.largest_hole = float(max((areas[k - 1] for k in range(1, n) if touching[k]), default=0.0))
    if big:
        k = big[0]
        x, y, w, h = (int(stats[k, c]) for c in (cv2.CC_STAT_LEFT, cv2.CC_STAT_TOP, cv2.CC_STAT_WIDTH,
                                                cv2.CC_STAT_HEIGHT))
        raise CameraError(f"the depth frame has a hole of {100 * areas[k - 1]:.1f} % of the image at x {x}..{x + w}, "
                          f"y {y}..{y + h} (limit {100 * max_hole_area:.1f} %)", source=source,
                          fix="clear the occlusion or reflection there; or raise depth.max_hole_area in the "
                              "calibration")
    filled = _inpaint(depth, invalid)
    report.filled_pixels = int(invalid.sum())
    return filled, report


def _inpaint(depth: np.ndarray, invalid: np.ndarray) -> np.ndarray:
    """Telea inpainting of the invalid pixels (valid pixels unchanged), on the depth scaled to 16 bits (OpenCV's
    inpainting of float images is not reliable; 16 bits keep sub-millimetre steps over a 2 m range)."""
    import cv2

    valid = depth[~invalid]
    lo, hi = float(valid.min()), float(valid.max())
    scale = max(hi - lo, 1e-6) / 65535.0
    norm = np.where(invalid, 0.0, np.round((depth - lo) / scale)).astype(np.uint16)
    painted = cv2.inpaint(norm, invalid.astype(np.uint8), 3, cv2.INPAINT_TELEA)
    out = depth.copy()
    out[invalid] = painted[invalid].astype(np.float32) * scale + lo
    return out


__all__ = ["repair_depth", "DepthRepair"]
