"""Random clutter like the prior work's training scenes: objects dropped onto the table."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from iosg_cli.scene.colors import parse_color
from iosg_cli.scene.schema import GeneratorSpec, ObjectSpec
from iosg_cli.sim.shapes import DEFAULT_SIZES
from iosg_cli.types import Workspace


def object_set_files(entries: tuple[str, ...]) -> list[str]:
    """URDF files from the generator's object sets: files, folders, or 'pybullet_data:SUBDIR'."""
    files: list[str] = []
    for entry in entries:
        if entry.startswith("pybullet_data:"):
            import pybullet_data

            path = Path(pybullet_data.getDataPath()) / entry.split(":", 1)[1]
        else:
            path = Path(entry)
        if path.is_dir():
            files.extend(sorted(str(p) for p in path.rglob("*.urdf")))
        elif path.is_file():
            files.append(str(path))
    return files


def sample_objects(gen: GeneratorSpec, ws: Workspace, rng: np.random.Generator) -> list[ObjectSpec]:
    """m obstacles and n potential targets of random shapes and colours; the first potential target is the target."""
    cx, cy = ws.center
    extra = object_set_files(gen.object_sets)
    specs: list[ObjectSpec] = []
    total = gen.n_targets + gen.n_obstacles
    for k in range(total):
        is_candidate = k < gen.n_targets
        colors = gen.target_colors if is_candidate else gen.obstacle_colors
        color = parse_color(colors[int(rng.integers(len(colors)))])
        pos = (cx + float(rng.uniform(-gen.region[0], gen.region[0])),
               cy + float(rng.uniform(-gen.region[1], gen.region[1])),
               gen.drop_height + 0.02 * (k % 3))
        rpy = (0.0, 0.0, float(rng.uniform(-math.pi, math.pi)))
        name = f"{'target' if k == 0 else ('candidate' if is_candidate else 'obstacle')}{k}"
        if extra and not is_candidate and rng.random() < 0.5:
            specs.append(ObjectSpec(name=name, urdf=extra[int(rng.integers(len(extra)))], color=color,
                                    position=pos, orientation=rpy, target=False))
            continue
        shape = gen.shapes[int(rng.integers(len(gen.shapes)))]
        scale = 1.0 + float(rng.uniform(-gen.size_jitter, gen.size_jitter))
        size = tuple(s * scale for s in DEFAULT_SIZES[shape])
        specs.append(ObjectSpec(name=name, shape=shape, size=size, color=color, position=pos, orientation=rpy,
                                target=(k == 0)))
    return specs
