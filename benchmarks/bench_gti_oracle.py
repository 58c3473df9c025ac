"""The heuristic oracle on coordination cases in the GTI / VPG text format, imported with the CLI.

    python benchmarks/bench_gti_oracle.py [--cases DIR --mesh-dir DIR] [--trials 3] [--workers 2]

Without --cases it first writes fresh coordination cases (seed 100, not the
shipped ones) in the GTI format with their block meshes; with --cases it runs
on any folder of GTI .txt cases (the prior work's own, say). Each case goes
through `iosg scenes import-gti`, then `iosg eval --policy heuristic`.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

from iosg_cli.fileio import atomic_write_json


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", type=Path, default=None, help="folder of GTI .txt cases")
    ap.add_argument("--mesh-dir", type=Path, default=None)
    ap.add_argument("--count", type=int, default=10)
    ap.add_argument("--seed", type=int, default=100)
    ap.add_argument("--trials", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="benchmarks/results/gti_oracle.json")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        cases, mesh_dir = args.cases, args.mesh_dir
        if cases is None:
            from iosg_cli.scene.cases import build_cases
            from iosg_cli.scene.gti_export import export_gti_case

            cases, mesh_dir = tmp / "cases", tmp / "meshes"
            for scene in build_cases("coordination", args.count, args.seed, prefix="gti"):
                export_gti_case(scene, cases / f"{scene.name}.txt", mesh_dir)
        scenes = tmp / "scenes"
        scenes.mkdir()
        for case in sorted(Path(cases).glob("*.txt")):
            subprocess.run([sys.executable, "-m", "iosg_cli", "scenes", "import-gti", str(case), "--mesh-dir",
                            str(mesh_dir), "--out", str(scenes / f"{case.stem}.yaml"), "--no-settle"], check=True,
                           stdout=subprocess.DEVNULL)
        out = tmp / "results.json"
        subprocess.run([sys.executable, "-m", "iosg_cli", "eval", str(scenes), "--policy", "heuristic",
                        "--trials", str(args.trials), "--workers", str(args.workers), "--out", str(out)], check=True)
        report = json.loads(out.read_text())
    summary = {"source": str(args.cases) if args.cases else f"generated GTI-format cases (seed {args.seed})",
               "cases": [{k: c[k] for k in ("scene", "success_rate", "mean_motions", "invalid_trials")}
                         for c in report["cases"]],
               "overall": report["overall"], "trials_per_case": args.trials}
    atomic_write_json(args.out, summary)
    print(json.dumps(summary["overall"], indent=2))


if __name__ == "__main__":
    main()
