"""``iosg run-real`` through the hardware code path on the simulator's camera and robot, and its replay.

    python benchmarks/bench_run_real.py [--group coordination] [--out benchmarks/results/run_real.json]

One run per shipped scene of the group (seed 0, the default policy and shipped models, 5 motions at most):
success, motions, the median capture / perception / decision / execution times per motion, and whether
replaying each record (``replay`` camera + ``dry-run`` robot answering from the record) gives the same
actions, robot commands and decisions.
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
from pathlib import Path

import numpy as np

from iosg_cli.fileio import atomic_write_json
from iosg_cli.real.calibration import load_calibration, sim_calibration
from iosg_cli.real.drivers import DriverContext
from iosg_cli.real.record import RunRecorder
from iosg_cli.real.replay import DryRunRobot, ReplayCamera
from iosg_cli.real.run import RunConfig, load_reference, run_real
from iosg_cli.real.setup import policy_options
from iosg_cli.real.sim_drivers import SimCamera, SimRobot
from iosg_cli.scene.shipped import shipped_scene_files


def one_scene(scene: Path, config: RunConfig, folder: Path) -> dict:
    cal = sim_calibration()
    context = DriverContext(calibration=cal, say=lambda text: None)
    camera = SimCamera(context, scene=str(scene), seed=0)
    robot = SimRobot(context)
    record = folder / scene.stem
    result = run_real(camera, robot, cal, camera.reference_view(), config,
                      recorder=RunRecorder(record, {"scene": scene.stem}))
    replay_cal = load_calibration(record / "calibration.yaml")
    ctx = DriverContext(calibration=replay_cal, say=lambda text: None)
    again = run_real(ReplayCamera(ctx, path=str(record)), DryRunRobot(ctx, answers=str(record)), replay_cal,
                     load_reference(record / "reference.npz"), config)
    same = all([s[k] for s in result.steps] == [s[k] for s in again.steps] for k in ("action", "command", "decision"))
    return {"scene": scene.stem, "success": result.success, "motions": result.motions, "reason": result.reason,
            "replay_identical": bool(same), "timings": [s["timings"] for s in result.steps]}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--group", default="coordination")
    ap.add_argument("--max-motions", type=int, default=5)
    ap.add_argument("--out", default="benchmarks/results/run_real.json")
    args = ap.parse_args()
    config = RunConfig(policy_options=policy_options("iosg-coordinator", None, None, "cpu", True),
                       max_motions=args.max_motions)
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        for scene in shipped_scene_files(args.group):
            runs.append(one_scene(scene, config, Path(tmp)))
            print(runs[-1]["scene"], runs[-1]["success"], runs[-1]["motions"], runs[-1]["replay_identical"])
    steps = [t for r in runs for t in r["timings"]]
    median = {k: float(np.median([t[k] for t in steps])) for k in ("capture_s", "perceive_s", "decide_s", "execute_s")}
    report = {"group": args.group, "policy": config.policy, "max_motions": args.max_motions, "runs": runs,
              "success_rate": float(np.mean([r["success"] for r in runs])),
              "mean_motions": float(np.mean([r["motions"] for r in runs])),
              "replay_identical": int(sum(r["replay_identical"] for r in runs)), "median_step": median,
              "motions_timed": len(steps),
              "machine": {"cpus": os.cpu_count(), "platform": platform.platform()}}
    atomic_write_json(args.out, report)
    print({k: v for k, v in report.items() if k != "runs"})


if __name__ == "__main__":
    main()
