"""DQN speed on CPU threads: one coordinator decision (perception excluded) and one TD learning step.

    python benchmarks/bench_dqn.py [--threads 2] [--model zoo:coordination-default] [--config '{"width": 16}']

A decision is ``policy.coordinator.decide`` on one observation, as the coordinator policies call it:
build s_t from the heightmaps and S, run the DQN over all K rotations (both heads, ``DQNModel.q_maps``),
take the best grasp and push, the five features, the crop m_t, and f_a's p_c. Perception (segmentation,
similarity, projection) is excluded: the observations are synthetic heightmaps with S already painted. The
shipped bundle's DQN and f_a are timed (``--config`` times a freshly initialised DQN of that configuration
instead, with the bundle's f_a). Reported beside it, in the same interleaved loop: ``q_maps`` alone, and a per-part
breakdown (medians of separately timed parts).

A TD step is ``td_step`` on a batch of ``--batch`` transitions: target-network forward over all rotations
of the next states, online forward at the executed rotations, Huber loss, backward, Adam. It is timed on a
ready tensor batch, and the batch's assembly from compact replay states (``collate``) separately. Numbers
are recorded (JSON + README), not asserted. The machine block says how busy the CPU was (load averages,
and how much faster two threads ran a fixed matrix product than one, right before the decisions).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
import types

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


def _interleaved(fns: dict, inputs: list, warmup: int, repeats: int) -> dict:
    """Each function once per round on the same input, the order alternating: the same load for all."""
    for k in range(warmup):
        for fn in fns.values():
            fn(inputs[k % len(inputs)])
    times = {name: [] for name in fns}
    items = list(fns.items())
    for k in range(repeats):
        for name, fn in (items if k % 2 == 0 else items[::-1]):
            t0 = time.perf_counter()
            fn(inputs[k % len(inputs)])
            times[name].append(time.perf_counter() - t0)
    return {name: _stats(t) for name, t in times.items()}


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


def _observation(parts: dict):
    """What ``decide`` reads of an Observation: the colour and depth heightmaps and S."""
    heightmaps = types.SimpleNamespace(color=parts["color"], depth=parts["depth"].astype(np.float32))
    return types.SimpleNamespace(heightmaps=heightmaps, similarity=parts["similarity"].astype(np.float32) / 255.0)


def _two_thread_speedup(threads: int) -> float:
    """How much faster ``threads`` threads run a fixed matrix product than one (2.0: two idle cores)."""
    a = torch.rand(600, 600)
    out = {}
    for n in (1, threads, 1, threads):
        torch.set_num_threads(n)
        t0 = time.perf_counter()
        for _ in range(20):
            a @ a
        out.setdefault(n, []).append(time.perf_counter() - t0)
    torch.set_num_threads(threads)
    return round(min(out[1]) / min(out[threads]), 2) if threads > 1 else 1.0


def _parts(dqn, coordinator, obs, repeats: int) -> dict:
    """Median ms of each step of a decision, timed separately (the same calls ``decide`` makes)."""
    from iosg_cli.models.coordinator.features import best_q_index, features_from_maps, grasp_crop
    from iosg_cli.policy.coordinator import similarity_input

    times: dict[str, list[float]] = {}

    def timed(name, fn):
        t0 = time.perf_counter()
        out = fn()
        times.setdefault(name, []).append(time.perf_counter() - t0)
        return out

    for k in range(repeats + 3):
        o = obs[k % len(obs)]
        hms = o.heightmaps
        depth = np.nan_to_num(hms.depth.astype(np.float32), nan=0.0)
        s = similarity_input(o)
        state = timed("build_state", lambda: build_state(hms.color, depth, s))
        q_push, q_grasp = timed("q_maps", lambda: dqn.q_maps(state))
        grasp, push = timed("argmax", lambda: (best_q_index(q_grasp, depth > 0.01), best_q_index(q_push)))
        features, _ = timed("features", lambda: features_from_maps(float(q_grasp[grasp]), float(q_push[push]), s,
                                                                  depth, 0))
        crop = timed("crop", lambda: grasp_crop(depth, grasp[1], grasp[2], grasp[0] * 2 * np.pi / q_grasp.shape[0]))

        def f_a():
            threads = torch.get_num_threads()
            torch.set_num_threads(1)
            try:
                with torch.inference_mode():
                    return coordinator.confidence(features, crop)
            finally:
                torch.set_num_threads(threads)

        timed("f_a", f_a)
    return {name: round(float(1000 * np.median(t[3:])), 3) for name, t in times.items()}


def main():
    from iosg_cli.policy.coordinator import decide, load_bundle

    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--size", type=int, default=224)
    ap.add_argument("--batch", type=int, default=4)
    ap.add_argument("--model", default="zoo:coordination-default", help="bundle whose DQN and f_a are timed")
    ap.add_argument("--config", default="", help="DQNConfig fields as JSON: time a fresh DQN of this configuration")
    ap.add_argument("--repeats", type=int, default=60)
    ap.add_argument("--td-repeats", type=int, default=20)
    ap.add_argument("--out", default="benchmarks/results/dqn.json")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    load_before = os.getloadavg()
    bundle_dqn, coordinator = load_bundle(args.model, "coordinator")
    dqn = bundle_dqn if not args.config else DQNModel(heightmap_size=args.size, **json.loads(args.config))
    dqn.eval()
    states = [_scene(rng, args.size) for _ in range(2 * args.batch)]
    observations = [_observation(p) for p in states[:4]]

    speedup = _two_thread_speedup(args.threads)
    load_decisions = os.getloadavg()
    runs = _interleaved({
        "decision": lambda o: decide(dqn, o, 0, coordinator),
        "q_maps": lambda o: dqn.q_maps(build_state(o.heightmaps.color, o.heightmaps.depth, o.similarity)),
    }, observations, 5, args.repeats)
    parts = _parts(dqn, coordinator, observations, max(10, args.repeats // 2))

    model = DQNModel(heightmap_size=args.size, **json.loads(args.config or "{}"))    # TD steps: a fresh DQN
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
    cpu = next((line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name")),
               platform.processor()) if os.path.exists("/proc/cpuinfo") else platform.processor()
    report = {
        "machine": {"cpus": os.cpu_count(), "cpu": cpu, "threads": args.threads, "python": platform.python_version(),
                    "torch": torch.__version__, "platform": platform.platform(),
                    "load_average_before": [round(v, 2) for v in load_before],
                    "load_average_at_decisions": [round(v, 2) for v in load_decisions],
                    "load_average_after": [round(v, 2) for v in os.getloadavg()],
                    "two_thread_matmul_speedup": speedup},
        "heightmap": args.size, "rotations": dqn.config.num_rotations, "parameters": dqn.num_parameters(),
        "checkpoint": args.model if not args.config else None,
        "decision_definition": "policy.coordinator.decide: s_t, DQN q_maps over all rotations and both heads, "
                               "best grasp and push, five features, m_t, f_a's p_c (perception excluded)",
        "decision": runs["decision"], "q_maps": runs["q_maps"], "decision_parts_ms_median": parts,
        "td_step": {**step, "batch": args.batch, "done_in_batch": 0},
        "td_step_stored_future": {**stored_step, "batch": args.batch, "includes_collate": True},
        "collate": {**collate_t, "batch": args.batch},
        "model": dqn.config.to_dict(),
    }
    atomic_write_json(args.out, report)
    print(json.dumps({k: report[k] for k in ("machine", "decision", "q_maps",
                                             "decision_parts_ms_median", "td_step", "td_step_stored_future")},
                     indent=1))


if __name__ == "__main__":
    main()
