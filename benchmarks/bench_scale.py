"""Scaling out: eval trials per minute and gen-data objects per minute, local processes vs Ray, 1 vs 2 workers.

    python benchmarks/bench_scale.py [--trials 4] [--objects 8] [--workers 1 2] [--ray-address auto]

Every set-up runs the same jobs (the heuristic on the coordination group; the first objects of the
built-in catalogue); the results are checked to be identical across set-ups, then the timings are
written to benchmarks/results/scale.json. Ray is started here with as many CPUs as workers (or, with
--ray-address, a running cluster is joined: e.g. one emulated on this machine with 'ray start --head'
plus a second 'ray start --address HEAD:6379'); its start-up time is measured apart.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

from iosg_cli.fileio import atomic_write_json




def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=2, help="Trials per coordination scene.")
    ap.add_argument("--objects", type=int, default=8, help="Objects rendered by gen-data.")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--ray-address", default=None)
    ap.add_argument("--out", default="benchmarks/results/scale.json")
    args = ap.parse_args()

    import ray

    from iosg_cli.data.catalog import builtin_catalog
    from iosg_cli.data.gendata import GenDataConfig, generate
    from iosg_cli.evaluation.runner import EvalConfig, run_evaluation, without_timings
    from iosg_cli.parallel.executor import LOCAL_RAY_SYSTEM, ExecutorConfig
    from iosg_cli.scene.shipped import resolve_shipped

    scenes = resolve_shipped("coordination")
    catalog = builtin_catalog()[: args.objects]
    gen_cfg = GenDataConfig(views_per_object=4, refs_per_object=2)
    report = {"machine": {"cpus": os.cpu_count()}, "ray_version": ray.__version__, "ray_address": args.ray_address,
              "eval": [], "gen_data": [], "config": {"trials_per_scene": args.trials, "scenes": len(scenes),
                                                    "objects": len(catalog), "views": 4, "refs": 2}}
    reference_eval, reference_files = None, None
    for backend in ("local", "ray"):
        for workers in args.workers:
            ray_start = None
            if backend == "ray":
                t0 = time.perf_counter()
                if args.ray_address:
                    ray.init(address=args.ray_address, logging_level="ERROR", log_to_driver=False)
                else:
                    ray.init(num_cpus=workers, include_dashboard=False, logging_level="ERROR", log_to_driver=False,
                             _system_config=LOCAL_RAY_SYSTEM)
                ray_start = time.perf_counter() - t0
            address = args.ray_address if backend == "ray" else None
            t0 = time.perf_counter()
            results = run_evaluation(scenes, EvalConfig(trials=args.trials, workers=workers, backend=backend,
                                                        ray_address=address))
            seconds = time.perf_counter() - t0
            rows = without_timings(results)
            reference_eval = reference_eval or rows
            report["eval"].append({"backend": backend, "workers": workers, "trials": len(results),
                                   "seconds": seconds, "trials_per_minute": 60 * len(results) / seconds,
                                   "ray_start_seconds": ray_start, "same_results": rows == reference_eval})
            with tempfile.TemporaryDirectory() as tmp:
                t0 = time.perf_counter()
                index = generate(Path(tmp) / "data", catalog, gen_cfg,
                                 executor=ExecutorConfig(backend, workers, address))
                seconds = time.perf_counter() - t0
                files = {e["id"]: (Path(tmp) / "data" / e["file"]).read_bytes() if e.get("views") else None
                         for e in index["objects"]}
            reference_files = reference_files or files
            report["gen_data"].append({"backend": backend, "workers": workers, "objects": len(catalog),
                                       "seconds": seconds, "objects_per_minute": 60 * len(catalog) / seconds,
                                       "same_files": files == reference_files})
            if backend == "ray":
                ray.shutdown()
            print(json.dumps({"eval": report["eval"][-1], "gen_data": report["gen_data"][-1]}))
    atomic_write_json(args.out, report)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
