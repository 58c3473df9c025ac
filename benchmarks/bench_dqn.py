"""DQN speed on CPU threads: one decision (all K rotations, both heads) and one TD learning step.

    python benchmarks/bench_dqn.py [--threads 2] [--size 224] [--config '{"width": 16}']

A decision is ``DQNModel.q_maps`` on one (5, H, W) state, as a policy calls
it (numpy maps out). A TD step is ``td_step`` on a batch of ``--batch``
transitions: target-network forward over all rotations of the next states,
online forward at the executed rotations, Huber loss, backward, Adam. It is
timed on a ready tensor batch, and the batch's assembly from compact replay
states (``collate``) separately. Numbers are recorded (JSON + README), not
asserted.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np
import torch

from iosg_cli.fileio import atomic_write_json
from iosg_cli.models.dqn import DQNModel, build_state
from iosg_cli.train.dqn_update import DQNUpdateConfig, collate, make_optimizer, make_target, td_step
from iosg_cli.train.replay import compact_state


def _stats(seconds: list[float]) -> dict:
    ms = 1000.0 * np.asarray(seconds)
    return {"ms_median": float(np.median(ms)), "ms_p90": float(np.percentile(ms, 90)), "ms_mean": float(ms.mean()),
            "repeats": len(seconds)}


def _time(fn, warmup: int, repeats: int) -> dict:
    for _ in range(warmup):
        fn()
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return _stats(out)


def _scene(rng: np.random.Generator, size: int) -> dict:
    """A heightmap-like state: a few boxes of colour and height on a table, one of them the likely target."""
    color = np.full((size, size, 3), 90, np.uint8)
    depth = np.zeros((size, size), np.float32)
    sim = np.zeros((size, size), np.float32)
    for k in range(8):
        i, j = rng.integers(10, size - 40, 2)
        h, w = rng.integers(12, 36, 2)
        color[i:i + h, j:j + w] = rng.integers(0, 256, 3)
        depth[i:i + h, j:j + w] = rng.uniform(0.02, 0.08)
        sim[i:i + h, j:j + w] = 0.9 if k == 0 else rng.uniform(0, 0.3)
    return compact_state(color, depth, sim)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--size", type=int, default=224)
    ap.add_argument("--batch", type=int, default=4)
    ap.add_argument("--config", default="{}", help="DQNConfig fields as JSON (default: the default model)")
    ap.add_argument("--repeats", type=int, default=50)
    ap.add_argument("--td-repeats", type=int, default=20)
    ap.add_argument("--out", default="benchmarks/results/dqn.json")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    load_before = os.getloadavg()
    model = DQNModel(heightmap_size=args.size, **json.loads(args.config))
    states = [_scene(rng, args.size) for _ in range(2 * args.batch)]
    state = build_state(states[0]["color"], states[0]["depth"].astype(np.float32),
                        states[0]["similarity"].astype(np.float32) / 255.0)
    decision = _time(lambda: model.q_maps(state), 5, args.repeats)

    cfg = DQNUpdateConfig(batch_size=args.batch)
    target = make_target(model)
    optimizer = make_optimizer(model, cfg)
    k = model.config.num_rotations
    transitions = [{"state": states[b], "next_state": states[args.batch + b],
                    "action": np.array([b % 2, int(rng.integers(k)), int(rng.integers(args.size)),
                                        int(rng.integers(args.size))]),
                    "reward": 0.5 * (b % 3), "done": False} for b in range(args.batch)]
    collate_t = _time(lambda: collate(transitions), 2, args.td_repeats)
    batch = collate(transitions)
    step = _time(lambda: td_step(model, target, optimizer, batch, cfg), 3, args.td_repeats)
    stored_cfg = DQNUpdateConfig(batch_size=args.batch, stored_future=True)      # VPG-style stored next-state values
    stored = [dict(t, future=0.3) for t in transitions]
    stored_step = _time(lambda: td_step(model, target, optimizer, stored, stored_cfg), 3, args.td_repeats)
    report = {
        "machine": {"cpus": os.cpu_count(), "threads": args.threads, "python": platform.python_version(),
                    "torch": torch.__version__, "platform": platform.platform(),
                    "load_average_before": [round(v, 2) for v in load_before],
                    "load_average_after": [round(v, 2) for v in os.getloadavg()]},
        "heightmap": args.size, "rotations": k, "parameters": model.num_parameters(),
        "decision": decision, "td_step": {**step, "batch": args.batch, "done_in_batch": 0},
        "td_step_stored_future": {**stored_step, "batch": args.batch, "includes_collate": True},
        "collate": {**collate_t, "batch": args.batch},
        "model": model.config.to_dict(),
    }
    atomic_write_json(args.out, report)
    print(json.dumps({k: report[k] for k in ("parameters", "decision", "td_step", "td_step_stored_future", "collate")}, indent=1))


if __name__ == "__main__":
    main()
