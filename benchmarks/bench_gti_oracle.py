"""The heuristic oracle on coordination cases in the GTI / VPG text format, imported with the CLI.

    python benchmarks/bench_gti_oracle.py [--cases DIR --mesh-dir DIR] [--trials 3] [--workers 2]

Without --cases it first writes fresh coordination cases (seed 100, not the
shipped ones), settled, in the GTI format with their block meshes, each mesh file turned
by an axis-aligned rotation (``--frame-seed``; the importer has to recover the
shape frames) and measures how faithfully the import reproduces the original
world geometry and how far objects move while settling. With --cases it runs
on any folder of GTI .txt cases (the prior work's own, say). All cases go
through one `iosg scenes import-gti` call, then `iosg eval --policy heuristic`.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from iosg_cli.fileio import atomic_write_json


def _vertices(spec, mesh_vertices):
    import pybullet as pb

    quat = spec.quaternion if spec.quaternion is not None else pb.getQuaternionFromEuler(spec.orientation)
    return mesh_vertices @ np.array(pb.getMatrixFromQuaternion(quat)).reshape(3, 3).T + np.array(spec.position)


def geometry_match(originals, scenes) -> dict:
    """How many imported objects lie where the original blocks were (vertex sets within 2 mm)."""
    from scipy.spatial import cKDTree

    from iosg_cli.sim.meshes import prepare_mesh
    from iosg_cli.sim.shapes import DEFAULT_SIZES, watertight_obj

    def block_vertices(spec):
        size = tuple(s * spec.scale for s in (spec.size or DEFAULT_SIZES[spec.shape]))
        text = watertight_obj(spec.shape, size)
        return np.array([[float(v) for v in line.split()[1:4]] for line in text.splitlines() if line.startswith("v ")])

    worst, matched, total, cases_ok = [], 0, 0, 0
    for original, scene in zip(originals, scenes):
        ok = True
        for a, b in zip(original.objects, scene.objects):
            va = _vertices(a, block_vertices(a))
            vb = _vertices(b, prepare_mesh(b.mesh, b.scale).vertices)
            d = float(max(cKDTree(vb).query(va)[0].max(), cKDTree(va).query(vb)[0].max()))
            worst.append(d)
            total += 1
            matched += d <= 0.002
            ok &= d <= 0.002
        cases_ok += ok
    return {"objects_within_2mm": matched, "objects": total, "cases_all_within_2mm": cases_ok,
            "cases": len(scenes), "worst_mm": round(1000 * max(worst), 2)}


def settle_displacement(scenes) -> dict:
    from iosg_cli.scene.schema import JitterSpec
    from iosg_cli.sim.env import TabletopEnv

    moved = []
    for scene in scenes:
        with TabletopEnv() as env:
            env.load(replace(scene, jitter=JitterSpec(0.0, 0.0)), np.random.default_rng(0), reference=False)
            for obj in env.objects.values():
                moved.append(float(np.linalg.norm(np.array(env.pose(obj.body)[0]) - np.array(obj.spec.position))))
    return {"max_mm": round(1000 * max(moved), 2), "mean_mm": round(1000 * float(np.mean(moved)), 3),
            "objects_over_1cm": int(sum(m > 0.01 for m in moved)), "objects": len(moved)}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", type=Path, default=None, help="folder of GTI .txt cases")
    ap.add_argument("--mesh-dir", type=Path, default=None)
    ap.add_argument("--count", type=int, default=10)
    ap.add_argument("--seed", type=int, default=100)
    ap.add_argument("--frame-seed", type=int, default=100, help="turn the generated mesh files (-1: leave them)")
    ap.add_argument("--task", default=None, help="the --cases' task when their names say none (generated cases: "
                                                 "coordination)")
    ap.add_argument("--trials", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="benchmarks/results/gti_oracle.json")
    args = ap.parse_args()
    from iosg_cli.scene.loader import load_scene

    originals = None
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        cases, mesh_dir = args.cases, args.mesh_dir
        if cases is None:
            from iosg_cli.scene.cases import build_cases
            from iosg_cli.scene.gti_export import export_gti_case, settled_copy

            cases, mesh_dir = tmp / "cases", tmp / "meshes"
            # saved at rest, as the prior work saved its cases
            originals = [settled_copy(s) for s in build_cases("coordination", args.count, args.seed, prefix="gti")]
            for scene in originals:
                export_gti_case(scene, cases / f"{scene.name}.txt", mesh_dir,
                                frame_seed=None if args.frame_seed < 0 else args.frame_seed)
        scenes_dir = tmp / "scenes"
        case_files = sorted(Path(cases).glob("*.txt"))
        task = ["--task", args.task or "coordination"] if args.task or args.cases is None else []
        start = time.perf_counter()
        res = subprocess.run([sys.executable, "-m", "iosg_cli", "scenes", "import-gti", str(cases), "--mesh-dir",
                              str(mesh_dir), "--out", str(scenes_dir), "--no-settle", *task],
                             capture_output=True, text=True)
        import_s = time.perf_counter() - start
        if res.returncode != 0:
            sys.exit(res.stderr)
        print(res.stdout)
        scenes = [load_scene(scenes_dir / f"{c.stem}.yaml") for c in case_files]
        summary = {"source": str(args.cases) if args.cases else f"generated GTI-format cases (seed {args.seed})",
                   "mesh_files_turned": args.cases is None and args.frame_seed >= 0,
                   "import": {"cases": len(case_files), "wall_s": round(import_s, 2),
                              "per_case_s": round(import_s / len(case_files), 2),
                              "note": "one import-gti call in a new process: start-up and convex decompositions not yet cached included"}}
        if originals is not None:
            summary["geometry"] = geometry_match(originals, scenes)
        summary["settle"] = settle_displacement(scenes)
        out = tmp / "results.json"
        subprocess.run([sys.executable, "-m", "iosg_cli", "eval", str(scenes_dir), "--policy", "heuristic",
                        "--trials", str(args.trials), "--workers", str(args.workers), "--out", str(out)], check=True)
        report = json.loads(out.read_text())
    summary.update({"cases": [{k: c[k] for k in ("scene", "success_rate", "mean_motions", "invalid_trials")}
                              for c in report["cases"]],
                    "overall": report["overall"], "trials_per_case": args.trials})
    atomic_write_json(args.out, summary)
    print(json.dumps({k: summary[k] for k in ("import", "geometry", "settle", "overall") if k in summary}, indent=2))


if __name__ == "__main__":
    main()
