"""Layouts of test cases (coordination, confusing, exploration): objects placed as the prior work's cases.

Pure sampling, no simulator: ``sample_case`` draws the objects of one case; ``cases.build_cases`` keeps
the layouts whose settled scene matches the kind, and a training scene's ``generator: {layout: KIND}``
draws a new one each episode.
"""

from __future__ import annotations

import math

import numpy as np

from iosg_cli.scene.colors import parse_color
from iosg_cli.scene.schema import ObjectSpec
from iosg_cli.sim.shapes import DEFAULT_SIZES, SHAPES, arch_opening
from iosg_cli.sim.textures import TextureSpec

KINDS = ("coordination", "exploration", "confusing")
TARGET_COLORS = ("red", "orange", "yellow", "green", "blue", "violet")


def _radius(shape: str, size) -> float:
    sx, sy, _ = size
    return 0.5 * max(sx, sy)


def _on_table(shape: str, size, x, y, yaw, name, color, target=False, texture=None) -> ObjectSpec:
    return ObjectSpec(name=name, shape=shape, size=tuple(round(s, 4) for s in size), color=color, texture=texture,
                      position=(round(x, 4), round(y, 4), round(size[2] / 2 + 0.001, 4)),
                      orientation=(0.0, 0.0, round(yaw, 4)), target=target)


def _ring(rng, centre, target_r, shapes, n, color, prefix, gap=(0.0, 0.004)) -> list[ObjectSpec]:
    """Obstacles packed around a point, at random angles, almost touching."""
    specs, angles = [], np.sort(rng.uniform(0, 2 * math.pi, n))
    angles = (angles + np.linspace(0, 2 * math.pi, n, endpoint=False)) / 2
    for k, ang in enumerate(angles):
        shape = shapes[int(rng.integers(len(shapes)))]
        size = DEFAULT_SIZES[shape]
        yaw = ang + (math.pi / 2 if rng.random() < 0.6 else 0.0)
        # distance so that the obstacle's near side touches the target's radius
        half_along = 0.5 * (abs(size[0] * math.cos(yaw - ang)) + abs(size[1] * math.sin(yaw - ang)))
        dist = target_r + half_along + float(rng.uniform(*gap))
        x, y = centre[0] + dist * math.cos(ang), centre[1] + dist * math.sin(ang)
        specs.append(_on_table(shape, size, x, y, yaw, f"{prefix}{k}", color))
    return specs


def _sample(kind: str, rng: np.random.Generator) -> list[ObjectSpec]:
    grey = parse_color("block")
    centre = (0.5 + float(rng.uniform(-0.06, 0.06)), float(rng.uniform(-0.06, 0.06)))
    t_color_name = TARGET_COLORS[int(rng.integers(len(TARGET_COLORS)))]
    t_color = parse_color(t_color_name)
    others = [s for s in SHAPES if s != "arch"]
    if kind in ("coordination", "confusing"):
        t_shape = others[int(rng.integers(len(others)))]
        t_size = DEFAULT_SIZES[t_shape]
        target = _on_table(t_shape, t_size, *centre, float(rng.uniform(-math.pi, math.pi)), "target", t_color, True)
        t_r = 0.5 * min(t_size[0], t_size[1])
        n = int(rng.integers(5, 8))
        specs = [target] + _ring(rng, centre, t_r, SHAPES, n, grey, "obstacle")
        if rng.random() < 0.5:   # one object resting across the target's edge
            shape = ("cuboid", "cube")[int(rng.integers(2))]
            size = DEFAULT_SIZES[shape]
            ang = float(rng.uniform(0, 2 * math.pi))
            off = 0.5 * max(t_size[:2])
            specs.append(ObjectSpec(name="on_top", shape=shape, size=size, color=grey,
                                    position=(centre[0] + off * math.cos(ang), centre[1] + off * math.sin(ang),
                                              t_size[2] + size[2] / 2 + 0.01),
                                    orientation=(0.0, 0.0, ang)))
        if kind == "confusing":
            specs += _distractors(rng, centre, t_shape, t_color_name)
        return specs
    # exploration: the target hides under an arch or a roof, with other clusters around
    # a cuboid lying along the arch's tunnel (or between the roof's pillars), large enough to
    # exceed the 8 cm^2 visibility bar once uncovered
    t_size = (0.024, 0.045, 0.024)
    yaw = float(rng.uniform(-math.pi, math.pi))
    target = _on_table("cuboid", t_size, *centre, yaw, "target", t_color, True)
    if rng.random() < 0.5:
        a_size = (0.10, 0.05, 0.05)
        cover = [_on_table("arch", a_size, *centre, yaw, "arch", grey)]
        assert arch_opening(a_size)[0] > t_size[0]
    else:
        d = np.array([math.cos(yaw), math.sin(yaw)])
        pillar = (0.03, 0.07, 0.03)
        cover = [_on_table("cuboid", pillar, *(np.array(centre) + s * 0.033 * d), yaw, f"pillar{k}", grey)
                 for k, s in enumerate((-1, 1))]
        cover.append(ObjectSpec(name="roof", shape="cuboid", size=(0.10, 0.07, 0.012), color=grey,
                                position=(centre[0], centre[1], 0.03 + 0.006 + 0.002), orientation=(0.0, 0.0, yaw)))
    specs = [target] + cover
    # a second cluster elsewhere, and a few loose blocks next to the cover
    far = np.array(centre) + 0.13 * np.array([math.cos(yaw + math.pi / 2), math.sin(yaw + math.pi / 2)])
    if not (0.3 < far[0] < 0.7 and -0.2 < far[1] < 0.2):
        far = np.array(centre) - (far - np.array(centre))
    specs += _ring(rng, far, 0.02, others, 3, grey, "cluster")
    specs.append(_on_table("cube", DEFAULT_SIZES["cube"], far[0], far[1], 0.0, "cluster_core", grey))
    return specs


def sample_case(kind: str, rng: np.random.Generator) -> list[ObjectSpec]:
    """The objects of one case of ``kind`` (coordination, confusing, exploration) as ``build_cases`` lays
    them out, unchecked (a training scene's ``generator: {layout: KIND}`` draws one per episode; the
    simulator separates what was placed into each other, and a case it cannot load is skipped)."""
    return _sample(kind, rng)


def _distractors(rng, centre, t_shape, t_color_name) -> list[ObjectSpec]:
    """Same colour other shape, same shape other colour, and a textured object, in the workspace."""
    out = []
    spots = [(0.5 + 0.13 * math.cos(a), 0.13 * math.sin(a)) for a in rng.uniform(0, 2 * math.pi, 3)]
    other_shape = [s for s in SHAPES if s not in (t_shape, "arch")][int(rng.integers(4))]
    other_color = [c for c in TARGET_COLORS if c != t_color_name][int(rng.integers(5))]
    out.append(_on_table(other_shape, DEFAULT_SIZES[other_shape], *spots[0], float(rng.uniform(0, 3)),
                         "same_colour", parse_color(t_color_name)))
    out.append(_on_table(t_shape, DEFAULT_SIZES[t_shape], *spots[1], float(rng.uniform(0, 3)),
                         "same_shape", parse_color(other_color)))
    tex = TextureSpec(kind=("checker", "stripes", "noise")[int(rng.integers(3))],
                      colors=(parse_color(t_color_name), parse_color("white")), scale=6, seed=int(rng.integers(1000)))
    out.append(_on_table("cuboid", DEFAULT_SIZES["cuboid"], *spots[2], float(rng.uniform(0, 3)), "textured",
                         None, texture=tex))
    return out
