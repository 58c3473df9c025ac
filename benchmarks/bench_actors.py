"""Experience collection for train-dqn: the serial loop vs Ape-X-style actors (local processes, Ray, two Ray nodes).

    python benchmarks/bench_actors.py [--iterations 40] [--actors 1 2] [--multi-node] [--curve 0]

Each set-up trains the shipped default config's first stage (TSN similarity, depth segmenter,
the full-size DQN), cut to ``--iterations`` motions, from the same seed, in a fresh run folder,
and reports environment steps (motions) per second and learner updates (TD steps) per second.
``--multi-node`` emulates two nodes on this machine: ``ray start --head --num-cpus 1`` plus a second
``ray start --address 127.0.0.1:PORT --num-cpus 1``, joined with ``--ray-address``.
``--curve N`` also trains N motions serially and with 2 local actors and compares their learning
curves per environment step (target-grasp rate and reward over a moving window), written to
benchmarks/results/actors_curve.png. Results: benchmarks/results/actors.json.
"""

from __future__ import annotations

import argparse
import csv
import os
import subprocess
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from iosg_cli.fileio import atomic_write_json


def _config(iterations: int):
    from iosg_cli.train.dqn_config import load_config

    cfg = load_config()
    first = replace(cfg.stages[0], iterations=iterations)
    return replace(cfg, stages=[first], checkpoint_every=10 ** 6)


def _train(run: Path, iterations: int, actors: int, executor=None) -> dict:
    from iosg_cli.train.dqn import train_dqn

    t0 = time.perf_counter()
    summary = train_dqn(run, _config(iterations), seed=0, actors=actors, executor=executor)
    wall = time.perf_counter() - t0
    with open(run / "log.csv", newline="") as handle:
        log = list(csv.DictReader(handle))
    import json

    state = json.loads((run / "checkpoints" / (run / "checkpoints" / "last").read_text().strip()
                        / "trainer_state.json").read_text())
    grasps = [int(r["grasp_target"]) for r in log if r["primitive"] == "grasp"]
    return {"iterations": summary["iterations"], "episodes": summary["episodes"], "wall_seconds": wall,
            "env_steps_per_second": summary["iterations"] / wall,
            "learner_updates": state["updates"], "learner_updates_per_second": state["updates"] / wall,
            "learner_busy_updates_per_second": (state["updates"] / summary["learner_seconds"]
                                                if summary.get("learner_seconds") else None),
            "target_grasp_rate": float(np.mean(grasps)) if grasps else None,
            "mean_reward": float(np.mean([float(r["reward"]) for r in log])), "log": log}


def _ray_nodes(port: int) -> None:
    subprocess.run(["ray", "start", "--head", "--port", str(port), "--num-cpus", "1", "--include-dashboard",
                    "false", "--disable-usage-stats"], check=True, capture_output=True)
    subprocess.run(["ray", "start", "--address", f"127.0.0.1:{port}", "--num-cpus", "1", "--disable-usage-stats"],
                   check=True, capture_output=True)


def _curve_png(serial: list[dict], actors: list[dict], path: Path, window: int = 50) -> None:
    import cv2

    from iosg_cli.fileio import write_png

    h, w = 360, 640
    img = np.full((h, w, 3), 255, np.uint8)

    def moving(log):
        r = np.array([float(x["reward"]) for x in log])
        return np.convolve(r, np.ones(window) / window, mode="valid") if len(r) >= window else r

    curves = [(moving(serial), (40, 40, 220), "serial"), (moving(actors), (220, 80, 40), "2 actors")]
    top = max(max(c.max() for c, _, _ in curves if len(c)), 1e-6)
    steps = max(len(c) for c, _, _ in curves)
    for curve, colour, label in curves:
        pts = np.array([[40 + int((w - 60) * k / max(steps - 1, 1)), h - 40 - int((h - 80) * v / top)]
                        for k, v in enumerate(curve)], np.int32)
        if len(pts) > 1:
            cv2.polylines(img, [pts], False, colour, 2, cv2.LINE_AA)
        cv2.putText(img, label, (50, 30 + 20 * (label != "serial")), cv2.FONT_HERSHEY_SIMPLEX, 0.5, colour, 1)
    cv2.putText(img, f"reward, mean of {window} motions, against environment steps", (150, h - 12),
                cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1)
    write_png(path, img[:, :, ::-1].copy())


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--iterations", type=int, default=40)
    ap.add_argument("--actors", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--multi-node", action="store_true")
    ap.add_argument("--port", type=int, default=6390)
    ap.add_argument("--curve", type=int, default=0)
    ap.add_argument("--out", default="benchmarks/results/actors.json")
    args = ap.parse_args()

    from iosg_cli.parallel.executor import ExecutorConfig

    report = {"machine": {"cpus": os.cpu_count()}, "iterations": args.iterations, "setups": []}
    with tempfile.TemporaryDirectory() as tmp:
        runs = [("serial", "local", 0, None)]
        runs += [(f"{n} local actor(s)", "local", n, ExecutorConfig("local", n)) for n in args.actors]
        runs += [(f"{n} Ray actor(s), Ray started here", "ray", n, ExecutorConfig("ray", n)) for n in args.actors]
        for k, (name, backend, actors, executor) in enumerate(runs):
            row = _train(Path(tmp) / f"run{k}", args.iterations, actors, executor)
            row.pop("log")
            report["setups"].append({"setup": name, "backend": backend, "actors": actors, **row})
            print(report["setups"][-1], flush=True)
        if args.multi_node:
            _ray_nodes(args.port)
            try:
                address = f"127.0.0.1:{args.port}"
                row = _train(Path(tmp) / "multi", args.iterations, 2, ExecutorConfig("ray", 2, address))
                row.pop("log")
                report["setups"].append({"setup": "2 Ray actors on two emulated nodes (1 CPU each)",
                                         "backend": "ray", "actors": 2, **row})
                print(report["setups"][-1], flush=True)
            finally:
                subprocess.run(["ray", "stop", "--force"], capture_output=True)
        if args.curve:
            serial = _train(Path(tmp) / "curve-serial", args.curve, 0)
            actors = _train(Path(tmp) / "curve-actors", args.curve, 2, ExecutorConfig("local", 2))
            png = Path(args.out).with_name("actors_curve.png")
            _curve_png(serial["log"], actors["log"], png)
            report["curve"] = {"iterations": args.curve, "png": str(png)}
            for name, r in (("serial", serial), ("2 local actors", actors)):
                rewards = [float(x["reward"]) for x in r["log"]]
                half = len(rewards) // 2
                report["curve"][name] = {"target_grasp_rate": r["target_grasp_rate"], "mean_reward": r["mean_reward"],
                                         "mean_reward_first_half": float(np.mean(rewards[:half])),
                                         "mean_reward_second_half": float(np.mean(rewards[half:])),
                                         "env_steps_per_second": r["env_steps_per_second"]}
    atomic_write_json(args.out, report)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
