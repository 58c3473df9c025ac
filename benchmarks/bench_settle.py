"""Settling packed grids of a slightly non-cubic block: every overlap from 0 to 2 mm, every orientation.

    python benchmarks/bench_settle.py [--out benchmarks/results/settle.json] [--forms mesh,shape,imported]

A 3 x 3 grid of 5.01 x 5.01 x 5.00 cm blocks stands on the table with neighbours OVERLAP into each
other along x and y (the pitch is the block's extent along that axis less OVERLAP), for OVERLAP = 0,
0.05, ..., 2 mm and each of the 24 axis-aligned orientations of the block, in three forms:

  mesh      a mesh file of the block, turned by the orientation (as scenes name meshes)
  shape     the project's cuboid block, turned likewise
  imported  the mesh file written turned by the orientation and one GTI case per overlap with the blocks'
            untouched poses, all 41 cases of that file imported in one call (frames recovered, as
            `iosg scenes import-gti` does): the scenes the importer produces

Each scene is loaded as `iosg eval` loads a trial (separation, then settling), without jitter. Per block:
`placed`, the horizontal distance from where it was placed to where it rests, held against the 5 mm
limit (resolving a 2 mm overlap and the 0.5 mm collision margins shifts a corner block about 3 mm
along x and y); `dynamics`, the horizontal distance from where the separation left it (what the
solver did); the peak speed of any block at any step.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from iosg_cli.fileio import atomic_write_json

SIZE = (0.0501, 0.0501, 0.05)
OVERLAPS = tuple(round(0.00005 * k, 5) for k in range(41))
LIMIT = 0.005
FORMS = ("mesh", "shape", "imported")


def watch_settle(scene) -> dict:
    """Load ``scene`` as a trial does and measure how far (horizontally) and how fast its objects moved."""
    from iosg_cli.sim.env import TabletopEnv

    separated: dict[str, np.ndarray] = {}

    class Watched(TabletopEnv):
        def _separate(self, report):
            super()._separate(report)
            separated.update({o.name: np.array(self.pose(b)[0][:2]) for b, o in self.objects.items()})

    peak = [0.0]
    with Watched() as env:
        step = env.p.stepSimulation

        def stepping():
            step()
            for body in env.objects:
                peak[0] = max(peak[0], float(np.linalg.norm(env.p.getBaseVelocity(body)[0])))

        env.p.stepSimulation = stepping           # pybullet's own step, speeds read after each one
        report = env.load(scene, np.random.default_rng(0), reference=False)
        rest = {o.name: np.array(env.pose(b)[0][:2]) for b, o in env.objects.items()}
    placed = {s.name: float(np.linalg.norm(rest[s.name] - np.array(s.position[:2]))) if s.name in rest else np.inf
              for s in scene.objects}
    dynamics = {name: float(np.linalg.norm(rest[name] - separated[name])) if name in rest else np.inf
                for name in separated}
    return {"placed": max(placed.values()), "dynamics": max(dynamics.values()), "peak_speed": peak[0],
            "valid": report.valid, "kept": len(rest), "overlap": report.overlap,
            "anomalies": [f"{a.kind} {a.object}: {a.detail}" for a in report.anomalies]}


def _case_text(grid, mesh: str) -> str:
    """A GTI case of ``grid`` (a ``packed_grid``) in the prior work's frame (x less 1.0), its blocks the file
    ``mesh`` at their untouched poses."""
    from iosg_cli.scene.gti_import import X_OFFSET

    return "".join(f"{'red' if o.target else 'block'} {mesh} {o.position[0] - X_OFFSET:.6f} {o.position[1]:.6f} "
                   f"{o.position[2]:.6f} 0 0 0\n" for o in grid.objects)


def scenes_for(form: str, r: int, folder: Path, overlaps=OVERLAPS) -> list:
    """The grids of orientation ``r`` (index into ``axis_rotations()``) at each overlap, in one form."""
    from dataclasses import replace

    from iosg_cli.scene.cases import packed_grid
    from iosg_cli.scene.gti_export import _rotated_obj
    from iosg_cli.scene.gti_import import ImportOptions, import_gti_cases, parse_gti_case
    from iosg_cli.scene.mesh_frames import axis_rotations
    from iosg_cli.scene.schema import JitterSpec
    from iosg_cli.sim.shapes import watertight_obj

    rot = axis_rotations()[r].matrix
    text = watertight_obj("cuboid", SIZE)
    if form == "shape":
        return [packed_grid(SIZE, o, rot) for o in overlaps]
    if form == "mesh":
        mesh = folder / "block.obj"
        if not mesh.exists():
            mesh.write_text(text)
        return [packed_grid(SIZE, o, rot, mesh=str(mesh)) for o in overlaps]
    meshes, cases = folder / "meshes", folder / f"cases-{r}"
    meshes.mkdir(exist_ok=True)
    cases.mkdir(exist_ok=True)
    name = f"block-{r}.obj"
    (meshes / name).write_text(_rotated_obj(text, rot))
    paths = []
    for o in overlaps:
        path = cases / f"coordination-{1000 * o:.2f}mm.txt"
        path.write_text(_case_text(packed_grid(SIZE, o, rot), name))
        paths.append(path)
    result = import_gti_cases([parse_gti_case(p) for p in paths], meshes, ImportOptions())
    return [replace(s, jitter=JitterSpec(0.0, 0.0)) for s in result.scenes]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--forms", default=",".join(FORMS))
    ap.add_argument("--out", default="benchmarks/results/settle.json")
    args = ap.parse_args()
    forms = [f for f in args.forms.split(",") if f]
    unknown = sorted(set(forms) - set(FORMS))
    if unknown:
        sys.exit(f"unknown form(s) {', '.join(unknown)}: use {', '.join(FORMS)}")
    from iosg_cli.scene.mesh_frames import axis_rotations

    rots = axis_rotations()
    report = {"machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "platform": platform.platform(),
                          "load_average_at_start": [round(x, 2) for x in os.getloadavg()]},
              "block_m": list(SIZE), "grid": "3 x 3", "overlaps_mm": [round(1000 * o, 2) for o in OVERLAPS],
              "orientations": len(rots), "limit_mm": 1000 * LIMIT, "forms": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for form in forms:
            rows, settle_s = [], 0.0
            start = time.perf_counter()
            for r, rot in enumerate(rots):
                for overlap, scene in zip(OVERLAPS, scenes_for(form, r, Path(tmp))):
                    t0 = time.perf_counter()
                    row = watch_settle(scene)
                    settle_s += time.perf_counter() - t0
                    rows.append({"orientation": rot.name, "overlap_mm": round(1000 * overlap, 2), **row})
            wall = time.perf_counter() - start
            ok = [r["valid"] and r["kept"] == 9 and r["placed"] <= LIMIT for r in rows]
            worst = max(rows, key=lambda r: r["placed"])
            per_overlap = {}
            for r in rows:
                key = f"{r['overlap_mm']:.2f}"
                per_overlap[key] = max(per_overlap.get(key, 0.0), round(1000 * r["placed"], 3))
            report["forms"][form] = {
                "settles": len(rows), "within_limit": sum(ok), "valid": sum(r["valid"] for r in rows),
                "worst_placed_mm": round(1000 * worst["placed"], 3),
                "worst_at": {"orientation": worst["orientation"], "overlap_mm": worst["overlap_mm"]},
                "worst_dynamics_mm": round(1000 * max(r["dynamics"] for r in rows), 3),
                "worst_peak_speed_m_s": round(max(r["peak_speed"] for r in rows), 4),
                "median_placed_mm": round(1000 * float(np.median([r["placed"] for r in rows])), 3),
                "worst_placed_mm_by_overlap": per_overlap,
                "failures": [r for r, fine in zip(rows, ok) if not fine],
                "settle_s_mean": round(settle_s / len(rows), 3), "wall_s": round(wall, 1)}
            f = report["forms"][form]
            print(f"{form}: {f['within_limit']} / {f['settles']} within {1000 * LIMIT:.0f} mm, worst "
                  f"{f['worst_placed_mm']:.2f} mm ({worst['orientation']}, {worst['overlap_mm']:.2f} mm), dynamics "
                  f"{f['worst_dynamics_mm']:.2f} mm, peak {f['worst_peak_speed_m_s']:.3f} m/s, "
                  f"{f['settle_s_mean']:.3f} s per settle, {wall:.0f} s", flush=True)
    atomic_write_json(args.out, report)


if __name__ == "__main__":
    main()
