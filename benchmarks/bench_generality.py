"""Generality: coordination cases generated after training, round-tripped through the GTI text format.

    python benchmarks/bench_generality.py [--seed 20261219] [--count 20] [--trials 10] [--model zoo:coordination-default]

Generates ``--count`` coordination cases (``iosg scenes generate coordination``, the target packed among
blocks in contact) with a seed no training or tuning used, writes each in the GTI / VPG test-case format
(``iosg scenes export-gti``) and imports it back (``iosg scenes import-gti``), then runs ``iosg eval`` of
the learned coordinators and the heuristic oracle on the imported cases. Writes
benchmarks/results/generality.json (and the eval reports beside it).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

RESULTS = Path(__file__).parent / "results"


def iosg(*args: str) -> None:
    res = subprocess.run([sys.executable, "-m", "iosg_cli", *args], capture_output=True, text=True)
    if res.returncode != 0:
        raise SystemExit(f"iosg {' '.join(args)} failed:\n{res.stderr[-3000:]}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seed", type=int, default=20261219)
    ap.add_argument("--count", type=int, default=20)
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--model", default=None)
    ap.add_argument("--policies", default="iosg-coordinator,gti-coordinator,heuristic")
    ap.add_argument("--out", type=Path, default=RESULTS / "generality.json")
    args = ap.parse_args()
    started = time.perf_counter()
    report = {"machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                          "load_average_before": [round(v, 2) for v in os.getloadavg()]},
              "seed": args.seed, "count": args.count, "trials": args.trials, "model": args.model, "policies": {}}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        iosg("scenes", "generate", "coordination", "--out-dir", str(tmp / "generated"), "--count", str(args.count),
             "--seed", str(args.seed), "--prefix", "generality")
        (tmp / "imported").mkdir()
        for scene in sorted((tmp / "generated").glob("*.yaml")):
            case = tmp / "cases" / f"{scene.stem}.txt"
            case.parent.mkdir(exist_ok=True)
            iosg("scenes", "export-gti", str(scene), "--out", str(case), "--mesh-dir", str(tmp / "meshes"))
            iosg("scenes", "import-gti", str(case), "--mesh-dir", str(tmp / "meshes"), "--task", "coordination",
                 "--out", str(tmp / "imported" / f"{scene.stem}.yaml"))
        report["cases"] = len(list((tmp / "imported").glob("*.yaml")))
        for policy in args.policies.split(","):
            out = args.out.with_name(f"generality_{policy}.json")
            cmd = ["eval", str(tmp / "imported"), "--policy", policy, "--trials", str(args.trials),
                   "--workers", str(args.workers), "--seed", "0", "--out", str(out)]
            if args.model and policy != "heuristic":
                cmd += ["--model", args.model]
            t0 = time.perf_counter()
            iosg(*cmd)
            overall = json.loads(out.read_text()).get("overall", {})
            report["policies"][policy] = {"overall": overall, "seconds": round(time.perf_counter() - t0, 1),
                                          "report": out.name}
            print(policy, json.dumps(overall))
    report["seconds"] = round(time.perf_counter() - started, 1)
    report["machine"]["load_average_after"] = [round(v, 2) for v in os.getloadavg()]
    from iosg_cli.fileio import atomic_write_json

    atomic_write_json(args.out, report)


if __name__ == "__main__":
    main()
