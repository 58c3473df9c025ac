"""Procedural textures for domain randomisation (checker, stripes, noise), written as PNGs."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from iosg_cli.fileio import write_png

TEXTURE_KINDS = ("checker", "stripes", "noise", "patches", "image")


@dataclass(frozen=True)
class TextureSpec:
    kind: str = "checker"
    colors: tuple[tuple[float, float, float], ...] = ((1.0, 1.0, 1.0), (0.1, 0.1, 0.1))
    scale: int = 8           # cells (checker), bands (stripes) or blobs (noise) across the image
    seed: int = 0
    path: str | None = None  # kind == "image": an image file


def texture_image(spec: TextureSpec, size: int = 128) -> np.ndarray:
    """RGB uint8 texture image for a spec."""
    colors = np.array(spec.colors, dtype=np.float64) * 255.0
    yy, xx = np.mgrid[0:size, 0:size]
    cell = max(1, size // max(1, spec.scale))
    if spec.kind == "checker":
        idx = ((xx // cell + yy // cell) % len(colors))
    elif spec.kind == "stripes":
        idx = (xx // cell) % len(colors)
    elif spec.kind == "patches":
        # rectangles and discs of the palette's colours over the first one (labels, prints, decals)
        import cv2

        rng = np.random.default_rng(spec.seed)
        img = np.empty((size, size, 3), np.float64)
        img[:] = colors[0]
        for _ in range(spec.scale * 2):
            c = tuple(float(v) for v in colors[int(rng.integers(len(colors)))])
            x, y = (int(v) for v in rng.integers(0, size, 2))
            r = int(rng.integers(size // 16, size // 4))
            if rng.random() < 0.5:
                cv2.rectangle(img, (x - r, y - r // 2), (x + r, y + r // 2), c, -1)
            else:
                cv2.circle(img, (x, y), r // 2, c, -1)
        return img.astype(np.uint8)
    elif spec.kind == "noise":
        rng = np.random.default_rng(spec.seed)
        coarse = rng.random((spec.scale + 1, spec.scale + 1))
        import cv2

        smooth = cv2.resize(coarse, (size, size), interpolation=cv2.INTER_CUBIC)
        t = np.clip(smooth, 0, 1)[..., None]
        img = colors[0] * (1 - t) + colors[-1] * t
        return img.astype(np.uint8)
    else:
        raise ValueError(f"texture kind {spec.kind!r} has no procedural image")
    return colors[idx].astype(np.uint8)


def texture_file(spec: TextureSpec, cache_dir: Path) -> Path:
    """A PNG for the spec (the user's file for kind 'image'), cached by content."""
    if spec.kind == "image":
        if not spec.path:
            raise ValueError("texture kind 'image' needs a path")
        return Path(spec.path)
    key = hashlib.sha1(repr(spec).encode()).hexdigest()[:16]
    path = Path(cache_dir) / "textures" / f"{spec.kind}-{key}.png"
    if not path.exists():
        write_png(path, texture_image(spec))
    return path
