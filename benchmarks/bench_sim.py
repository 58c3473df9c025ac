"""Simulator speed in clutter: seconds per PUSH and GRASP, milliseconds per observation, eval trials per minute.

    python benchmarks/bench_sim.py [--out benchmarks/results/sim.json]

The primitives and observations are timed on the shipped coordination scenes
(the target among its neighbours), with the actions the heuristic would try
first: its best grasp of the target and its best push. Numbers are recorded
(JSON + README), not asserted. The same motions are also timed with the hand
always coming down from and lifting to the full approach height (0.30 m), for
comparison on the same machine.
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
from iosg_cli.policy import TrialContext, make_policy
from iosg_cli.scene.loader import load_scene
from iosg_cli.scene.shipped import resolve_shipped
from iosg_cli.sim.env import SimConfig, TabletopEnv
from iosg_cli.sim.primitives import PrimitiveConfig


def _loaded(env: TabletopEnv, scene, rng):
    """The scene settled, an observation (timed) and the heuristic looking at it (for its candidate actions)."""
    env.load(scene, rng)
    t0 = time.perf_counter()
    obs = env.observe()
    seconds = time.perf_counter() - t0
    policy = make_policy("heuristic")
    policy.reset(TrialContext(scene.name, scene.task, 5, rng, 16, simulator=env))
    return obs, seconds, policy


def primitive_times(repeats: int, config: SimConfig | None = None) -> dict:
    """PUSH, GRASP and observation times in clutter: the shipped coordination scenes, in turn."""
    push_t, grasp_t, obs_t, objects = [], [], [], []
    rng = np.random.default_rng(0)
    files = resolve_shipped("coordination")
    for k in range(repeats):
        scene = load_scene(files[k % len(files)])
        with TabletopEnv(config) as env:
            obs, seconds, policy = _loaded(env, scene, rng)
            obs_t.append(seconds)
            objects.append(len(env.objects))
            action = policy.grasp_candidates(obs.heightmaps.depth)[0].action
            t0 = time.perf_counter()
            env.step(action, obs.heightmaps.depth)
            grasp_t.append(time.perf_counter() - t0)
        with TabletopEnv(config) as env:
            obs, seconds, policy = _loaded(env, scene, rng)
            obs_t.append(seconds)
            action = policy.push_candidates(obs)[0].action
            t0 = time.perf_counter()
            env.step(action, obs.heightmaps.depth)
            push_t.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            env.observe()
            obs_t.append(time.perf_counter() - t0)
    return {"push_s": float(np.mean(push_t)), "push_s_max": float(np.max(push_t)),
            "grasp_s": float(np.mean(grasp_t)), "grasp_s_max": float(np.max(grasp_t)),
            "observation_ms": 1000 * float(np.mean(obs_t)), "observation_ms_max": 1000 * float(np.max(obs_t)),
            "repeats": repeats, "setting": f"shipped coordination scenes, {min(objects)}-{max(objects)} objects",
            "scenes": [f.stem for f in files]}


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
    report = {"machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "platform": platform.platform(),
                          "load_average_at_start": [round(x, 2) for x in os.getloadavg()]}}   # other work on the machine
    # one core for the primitive timings
    report["primitives"] = primitive_times(args.repeats)
    # the same motions with the hand always coming down from, and lifting to, the full approach height (0.30 m)
    full = SimConfig(primitives=PrimitiveConfig(clearance=1.0, lift=1.0))
    report["primitives_full_approach"] = primitive_times(args.repeats, full)
    report["eval"] = [eval_rate(w, args.trials, p) for p in ("random", "heuristic") for w in (1, 2)]
    atomic_write_json(args.out, report)
    print(report)


if __name__ == "__main__":
    main()
