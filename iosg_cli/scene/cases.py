"""Builders of test cases (coordination, exploration, confusing), each checked in the simulator.

A candidate layout is sampled, settled in pybullet and kept only if the
target's visibility matches the kind: partly visible and crowded for
coordination and confusing cases, fully hidden for exploration cases.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from iosg_cli.scene.case_layouts import KINDS, sample_case
from iosg_cli.scene.colors import parse_color
from iosg_cli.scene.schema import ObjectSpec, Scene

def check_case(scene: Scene, kind: str) -> tuple[bool, str]:
    """Settle the scene and test the target's visibility (and crowding) against the kind."""
    from iosg_cli.sim.env import TabletopEnv
    from iosg_cli.tasks.features import border_occupancy, count_clusters

    with TabletopEnv() as env:
        report = env.load(replace(scene, jitter=replace(scene.jitter, position=0.0, yaw=0.0)), np.random.default_rng(0))
        if not report.valid or report.anomalies:
            return False, "unstable"
        obs = env.observe()
        truth = env.truth()
        visible = truth.seg_heightmap == truth.target_id
        area = int(truth.target_footprint.sum())
        frac = visible.sum() / max(area, 1)
        r_b, _ = border_occupancy(visible, obs.heightmaps.depth)
        clusters = count_clusters(obs.heightmaps.depth)
    if kind == "exploration":
        return visible.sum() == 0 and clusters >= 2, f"target hidden, {clusters} clusters"
    ok = 0.25 <= frac and visible.sum() > 200 and r_b >= 0.4
    return ok, f"target {100 * frac:.0f} % visible, border occupancy {r_b:.2f}"


def build_cases(kind: str, count: int, seed: int = 0, prefix: str | None = None, max_tries: int = 200) -> list[Scene]:
    if kind not in KINDS:
        from iosg_cli.errors import IosgError

        raise IosgError(f"unknown case kind {kind!r}", source="KIND", fix=f"use one of: {', '.join(KINDS)}")
    rng = np.random.default_rng(seed)
    scenes = []
    tries = 0
    while len(scenes) < count and tries < max_tries:
        tries += 1
        specs = sample_case(kind, rng)
        name = f"{prefix or kind}-{len(scenes) + 1:02d}"
        task = "exploration" if kind == "exploration" else "coordination"
        scene = Scene(name=name, task=task, objects=specs)
        ok, why = check_case(scene, kind)
        if ok:
            scene.description = f"{kind} case: {why}"
            scenes.append(scene)
    return scenes


def packed_grid(size, overlap: float, rotation=None, mesh: str | None = None, n: int = 3,
                centre=(0.5, 0.0)) -> Scene:
    """An n x n grid of one block on the table, neighbours ``overlap`` metres into each other (no jitter).

    As in the prior work's packed coordination cases: the block (``size``, turned by the axis-aligned
    ``rotation``) stands with its lowest face on the table; the pitch along x and y is its extent
    along that axis less ``overlap``. ``mesh`` gives a mesh file of the block instead of the project's
    cuboid. The middle block is the target.
    """
    from iosg_cli.scene.mesh_frames import matrix_to_quaternion
    from iosg_cli.scene.schema import JitterSpec

    rot = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float)
    extent = np.abs(rot) @ np.asarray(size, dtype=float)
    kind = {"mesh": mesh} if mesh else {"shape": "cuboid", "size": tuple(float(s) for s in size)}
    objects = []
    for i in range(n):
        for j in range(n):
            middle = (i, j) == (n // 2, n // 2)
            x = centre[0] + (i - n // 2) * (extent[0] - overlap)
            y = centre[1] + (j - n // 2) * (extent[1] - overlap)
            objects.append(ObjectSpec(name="target" if middle else f"block{i}{j}",
                                      color=parse_color("red" if middle else "block"), target=middle,
                                      position=(float(x), float(y), float(extent[2] / 2)),
                                      quaternion=matrix_to_quaternion(rot), **kind))
    return Scene(name=f"packed-{1000 * overlap:.2f}mm", objects=objects, jitter=JitterSpec(0.0, 0.0),
                 description=f"{n} x {n} blocks {1000 * overlap:.2f} mm into each other")
