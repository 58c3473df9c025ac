"""Simulator speed: seconds per PUSH and GRASP, milliseconds per observation, eval trials per minute.

    python benchmarks/bench_sim.py [--out benchmarks/results/sim.json]

Numbers are recorded (JSON + README), not asserted.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from iosg_cli.fileio import atomic_write_json
from iosg_cli.geometry import make_action, world_to_pixel
from iosg_cli.scene.schema import ObjectSpec, Scene
from iosg_cli.sim.env import TabletopEnv
from iosg_cli.sim.shapes import SHAPES


def primitive_times(repeats: int) -> dict:
    push_t, grasp_t, obs_t = [], [], []
    rng = np.random.default_rng(0)
    for k in range(repeats):
        shape = SHAPES[k % len(SHAPES)]
        scene = Scene(name="bench", objects=[ObjectSpec(name="t", shape=shape, color=(1, 0, 0),
                                                        position=(0.5, 0.0, 0.05), target=True)])
        with TabletopEnv() as env:
            env.load(scene, rng)
            t0 = time.perf_counter()
            obs = env.observe()
            obs_t.append(time.perf_counter() - t0)
            i, j = world_to_pixel(0.5, 0.0, env.workspace)
            t0 = time.perf_counter()
            env.step(make_action("grasp", 4 if shape in ("cuboid", "arch", "half_cylinder", "triangle") else 0, i, j),
                     obs.heightmaps.depth)
            grasp_t.append(time.perf_counter() - t0)
        with TabletopEnv() as env:
            env.load(scene, rng)
            obs = env.observe()
            i, j = world_to_pixel(0.44, 0.0, env.workspace)
            t0 = time.perf_counter()
            env.step(make_action("push", 0, i, j), obs.heightmaps.depth)
            push_t.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            env.observe()
            obs_t.append(time.perf_counter() - t0)
    return {"push_s": float(np.mean(push_t)), "push_s_max": float(np.max(push_t)),
            "grasp_s": float(np.mean(grasp_t)), "grasp_s_max": float(np.max(grasp_t)),
            "observation_ms": 1000 * float(np.mean(obs_t)), "observation_ms_max": 1000 * float(np.max(obs_t)),
            "repeats": repeats}


def eval_rate(workers: int, trials: int, policy: str) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "r.json"
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "iosg_cli", "eval", "coordination", "--policy", policy,
                        "--trials", str(trials), "--workers", str(workers), "--out", str(out)],
                       check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        elapsed = time.perf_counter() - t0
    n = 8 * trials
    return {"workers": workers, "policy": policy, "trials": n, "seconds": elapsed, "trials_per_minute": 60 * n / elapsed}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="benchmarks/results/sim.json")
    ap.add_argument("--repeats", type=int, default=12)
    ap.add_argument("--trials", type=int, default=2)
    args = ap.parse_args()
    report = {"machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "platform": platform.platform()}}
    # one core for the primitive timings
    report["primitives"] = primitive_times(args.repeats)
    report["eval"] = [eval_rate(w, args.trials, p) for p in ("random", "heuristic") for w in (1, 2)]
    atomic_write_json(args.out, report)
    print(report)


if __name__ == "__main__":
    main()
