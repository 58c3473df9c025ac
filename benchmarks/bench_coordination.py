"""Coordination benchmarks: one decision of the learned coordinators, and a training run's iterations.

    python benchmarks/bench_coordination.py [--model zoo:coordination-default] [--run RUN]

Decision = everything after perception: s_t from the heightmaps and S, the DQN over all K rotations
(both heads), q_b, the five features, m_t and f_a (or the GTI classifier), on observations of the
shipped coordination scenes with S from the oracle. Training: the median seconds per iteration
(one motion, perception, the TD update, coordinator updates) from RUN/log.csv, and the run's wall
time from its iteration rows. Writes benchmarks/results/coordination.json.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import time
from pathlib import Path

import numpy as np
import torch

from iosg_cli.fileio import atomic_write_json


def _stats(seconds: list[float]) -> dict:
    ms = 1000.0 * np.asarray(seconds)
    return {"ms_median": float(np.median(ms)), "ms_p90": float(np.percentile(ms, 90)), "repeats": len(ms)}


def decision_times(model: str | None, repeats: int) -> dict:
    from iosg_cli.perception.pipeline import make_perceiver
    from iosg_cli.policy.coordinator import decide, load_bundle
    from iosg_cli.scene.loader import load_scene
    from iosg_cli.scene.shipped import scene_files
    from iosg_cli.sim.env import TabletopEnv

    perceive = make_perceiver("oracle", "oracle")
    observations = []
    with TabletopEnv() as env:
        for f in scene_files(["coordination"])[:4]:
            obs = env.reset(load_scene(f), 0)
            observations.append(perceive(obs, env.truth()))
    out = {}
    for variant, folder in (("iosg", "coordinator"), ("gti", "gti-coordinator")):
        dqn, coord = load_bundle(model, folder)
        for obs in observations:                            # warm-up
            decide(dqn, obs, 0, coord)
        times = []
        for k in range(repeats):
            obs = observations[k % len(observations)]
            t0 = time.perf_counter()
            decide(dqn, obs, 0, coord)
            times.append(time.perf_counter() - t0)
        out[variant] = _stats(times)
    return out


def training_times(run: Path) -> dict:
    with open(run / "log.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    seconds = np.array([float(r["seconds"]) for r in rows])
    state = {}
    pointer = run / "checkpoints" / "last"
    if pointer.is_file():
        state = json.loads((run / "checkpoints" / pointer.read_text().strip() / "trainer_state.json").read_text())
    wall = state.get("wall_seconds")
    stages = []
    if (run / "iosg-run.json").is_file():
        stages = json.loads((run / "iosg-run.json").read_text()).get("config", {}).get("stages", [])
    oracle_stages = {s.get("name") for s in stages if s.get("kind") == "oracle"}
    oracle_rows = [float(r["seconds"]) for r in rows if r["stage"] in oracle_stages]
    other_rows = [float(r["seconds"]) for r in rows if r["stage"] not in oracle_stages]
    return {"run": run.name, "iterations": len(rows), "warm_start_iterations": len(oracle_rows),
            "s_median_after_warm_start": float(np.median(other_rows)) if other_rows else None,
            "s_median_warm_start": float(np.median(oracle_rows)) if oracle_rows else None,
            "s_median": float(np.median(seconds)),
            "s_p90": float(np.percentile(seconds, 90)), "sum_of_iterations_h": float(seconds.sum() / 3600.0),
            "wall_hours": None if wall is None else float(wall) / 3600.0}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", default=None, help="bundle (default zoo:coordination-default)")
    ap.add_argument("--run", type=Path, default=None, help="a train-dqn run folder, for the iteration times")
    ap.add_argument("--repeats", type=int, default=60)
    ap.add_argument("--out", default="benchmarks/results/coordination.json")
    args = ap.parse_args()
    load_before = os.getloadavg()
    report = {"machine": {"cpus": os.cpu_count(), "threads": torch.get_num_threads(),
                          "python": platform.python_version(), "torch": torch.__version__,
                          "load_average_before": [round(v, 2) for v in load_before]},
              "decision": decision_times(args.model, args.repeats)}
    if args.run is not None:
        report["training"] = training_times(args.run)
    report["machine"]["load_average_after"] = [round(v, 2) for v in os.getloadavg()]
    atomic_write_json(args.out, report)
    print(report)


if __name__ == "__main__":
    main()
