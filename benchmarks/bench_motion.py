"""What a simulated motion costs: grasp tries, push tries and executed motions, in steps and seconds.

    python benchmarks/bench_motion.py --label before|after [--out benchmarks/results/motion.json] [--quick]
    python benchmarks/bench_motion.py --compare [--repeats 2]      # old and new motions, interleaved

Tries are what the heuristic oracle and the dense training labels simulate and undo on every
decision (``TabletopEnv.lookahead``): a grasp try executes the grasp; a push try executes the push
and lets the scene settle for at most 1 s, as ``iosg_cli/tasks/tries.py`` and the heuristic do.
Executed motions are ``TabletopEnv.step`` (the motion, the hand sent home and the settle after it)
on a freshly loaded copy of the same scene. The actions are the heuristic's first grasp and push
candidates on the shipped training scenes (generated drops, fixed seeds) and coordination scenes.

Every number is the process's CPU time (``time.process_time``: other work on the shared cores
counts less than in wall time), with the median over the tries of a kind. Each run is kept in the
JSON under its ``--label``, with the machine and load, so runs of two versions of the simulator code
(labels "before" and "after") can be compared; when both are there the speedups (ratio of medians per
kind) are printed and stored. Besides the times, a run records what the tries did (grasps that
held the target, how far pushes moved things), so a faster simulator can be checked for
unchanged outcomes, and ``--breakdown`` gives the simulation steps per phase of each motion and
the cost of one step at rest against objects, contacts and solver settings.

On a shared machine, runs at different times see different loads. ``--compare`` therefore also
runs the motions with every step simulated (``SimConfig.every_step()``: full descents, lifts and closes, Bullet's
default solver convergence, settles checked every 12 steps) and with the defaults on the
same scene states in one process, try by try in turn (``--repeats`` times each), and reports the
median of the per-try time ratios, with how far the outcomes differ: grasps that held the target
in one and not the other, and the largest difference in where any object ended after a push.
The same differences between the every-step motions and the same motions shifted by 0.2 mm (``noise``)
say how large a difference chaos alone makes.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_sim import _loaded  # noqa: E402  (the scene settled, an observation and the heuristic on it)

from iosg_cli.fileio import atomic_write_json  # noqa: E402
from iosg_cli.scene.loader import load_scene  # noqa: E402
from iosg_cli.scene.shipped import resolve_shipped  # noqa: E402
from iosg_cli.sim.env import TabletopEnv  # noqa: E402
from iosg_cli.types import Primitive  # noqa: E402

TRAINING = (("stage1-8-obstacles", 0), ("stage1-8-obstacles", 1), ("stage1-8-obstacles", 2),
            ("stage1-3-obstacles", 0), ("blocks-10", 0), ("blocks-coloured-12", 0))
KINDS = ("grasp_try", "push_try", "grasp_executed", "push_executed")


def machine() -> dict:
    return {"cpus": os.cpu_count(), "python": platform.python_version(), "platform": platform.platform(),
            "load_average_at_start": [round(x, 2) for x in os.getloadavg()]}   # other work on the machine


def scene_states(quick: bool) -> list[tuple[str, str, int]]:
    """(group, scene file, load seed) of every scene state the motions are timed on."""
    training = TRAINING[:2] if quick else TRAINING
    coordination = resolve_shipped("coordination")
    states = [("training", str(resolve_shipped(name)[0]), seed) for name, seed in training]
    states += [("coordination", str(f), 0) for f in (coordination[::3] if quick else coordination)]
    return states


class StepCounter:
    """Counts ``stepSimulation`` calls of a client (and, with ``phases``, which sim function made them)."""

    def __init__(self, env: TabletopEnv, phases: bool = False):
        self.n = 0
        self.phases: Counter = Counter()
        self.seconds: Counter = Counter()
        self._step = env.p.stepSimulation
        self._phases = phases
        env.p.stepSimulation = self

    def __call__(self, *args, **kwargs):
        self.n += 1
        if not self._phases:
            return self._step(*args, **kwargs)
        label = _phase(sys._getframe(1))
        t0 = time.process_time()
        result = self._step(*args, **kwargs)
        self.seconds[label] += time.process_time() - t0
        self.phases[label] += 1
        return result


def _phase(frame) -> str:
    """'primitive/part' of a step: the outermost and innermost iosg_cli.sim functions on the stack."""
    names = []
    while frame is not None:
        code = frame.f_code
        if "iosg_cli" in code.co_filename and "sim" in Path(code.co_filename).parts:
            name = code.co_name
            if name == "move" and "speed" in frame.f_locals:
                name = f"move(v={frame.f_locals['speed']:g}{', stop on contact' if frame.f_locals.get('stop_when_blocked') else ''})"
            if name not in ("step", "__call__"):
                names.append(name)
        frame = frame.f_back
    if not names:
        return "other"
    return names[-1] if len(names) == 1 else f"{names[-1]}/{names[0]}"


def _positions(env: TabletopEnv) -> dict[int, np.ndarray]:
    return {b: np.array(env.pose(b)[0]) for b in env.objects}


def _moved(env: TabletopEnv, before: dict[int, np.ndarray], target: int | None) -> tuple[float, float]:
    """(largest displacement of any object, the target's), metres; objects removed count as 0."""
    now = {b: np.array(env.pose(b)[0]) for b in env.objects if b in before}
    moves = {b: float(np.linalg.norm(now[b] - before[b])) for b in now}
    return max(moves.values(), default=0.0), moves.get(target, 0.0)


def grasp_try(env, action, depth, offset: float = 0.0) -> dict:
    counter_start = env.p.stepSimulation.n
    pos, theta, surface = env.action_geometry(action, depth)
    pos = np.asarray(pos, float) + np.array([offset, 0.0, 0.0])
    target = env.target.body if env.target else None
    t0, w0 = time.process_time(), time.perf_counter()
    with env.lookahead():
        out = env.execute(Primitive.GRASP, pos, theta, surface)
    cpu, wall = time.process_time() - t0, time.perf_counter() - w0
    return {"cpu_s": cpu, "wall_s": wall, "steps": env.p.stepSimulation.n - counter_start,
            "held_target": out.held_body is not None and out.held_body == target, "held": out.held_body is not None}


def push_try(env, action, depth, offset: float = 0.0) -> dict:
    counter_start = env.p.stepSimulation.n
    pos, theta, surface = env.action_geometry(action, depth)
    pos = np.asarray(pos, float) + np.array([offset, 0.0, 0.0])
    target = env.target.body if env.target else None
    before = _positions(env)
    t0, w0 = time.process_time(), time.perf_counter()
    with env.lookahead():
        env.execute(Primitive.PUSH, pos, theta, surface)
        env.settle(1.0)
        cpu, wall = time.process_time() - t0, time.perf_counter() - w0
        moved, moved_target = _moved(env, before, target)
        final = {int(b): [float(v) for v in env.pose(b)[0]] for b in env.objects}
    return {"cpu_s": cpu, "wall_s": wall, "steps": env.p.stepSimulation.n - counter_start,
            "moved_m": moved, "moved_target_m": moved_target, "final": final}


def executed(scene, seed: int, primitive: str, index: int, config=None) -> dict:
    """``env.step`` of the heuristic's ``index``-th candidate on a fresh load of the scene."""
    with TabletopEnv(config) as env:
        obs, _, policy = _loaded(env, scene, np.random.default_rng(seed))
        depth = obs.heightmaps.depth
        cands = policy.push_candidates(obs) if primitive == "push" else policy.grasp_candidates(depth)
        if len(cands) <= index:
            return {}
        counter = StepCounter(env)
        target = env.target.body if env.target else None
        before = _positions(env)
        t0, w0 = time.process_time(), time.perf_counter()
        result = env.step(cands[index].action, depth)
        cpu, wall = time.process_time() - t0, time.perf_counter() - w0
        moved, moved_target = _moved(env, before, target)
        return {"cpu_s": cpu, "wall_s": wall, "steps": counter.n, "motion_steps": result.outcome.sim_steps,
                "held_target": bool(result.grasped_target), "held": result.grasped is not None,
                "moved_m": moved, "moved_target_m": moved_target,
                "final": {int(b): [float(v) for v in env.pose(b)[0]] for b in env.objects}}


def run(quick: bool, pushes: int, grasps: int, config=None) -> dict:
    rows, observe = [], []
    for group, file, seed in scene_states(quick):
        scene = load_scene(file)
        with TabletopEnv(config) as env:
            t0 = time.process_time()
            obs, _, policy = _loaded(env, scene, np.random.default_rng(seed))
            load_s = time.process_time() - t0
            StepCounter(env)
            depth = obs.heightmaps.depth
            base = {"group": group, "scene": scene.name, "seed": seed, "objects": len(env.objects)}
            for k, cand in enumerate(policy.grasp_candidates(depth)[:grasps]):
                rows.append({**base, "kind": "grasp_try", "index": k, **grasp_try(env, cand.action, depth)})
            for k, cand in enumerate(policy.push_candidates(obs)[:pushes]):
                rows.append({**base, "kind": "push_try", "index": k, **push_try(env, cand.action, depth)})
            t0 = time.process_time()
            env.observe()
            env.truth()
            observe_s = time.process_time() - t0
        for primitive in ("grasp", "push"):
            row = executed(scene, seed, primitive, 0, config)
            if row:
                rows.append({**base, "kind": f"{primitive}_executed", "index": 0, **row})
        last = [r for r in rows if r["scene"] == scene.name and r["seed"] == seed]
        print(f"{group:12s} {scene.name:20s} seed {seed}: {base['objects']:2d} objects, load {load_s:.1f} s, "
              + ", ".join(f"{k} {1000 * np.median([r['cpu_s'] for r in last if r['kind'] == k]):.0f} ms"
                          for k in KINDS if any(r["kind"] == k for r in last))
              + f", observe+truth {1000 * observe_s:.0f} ms", flush=True)
        observe.append(observe_s)
    return {"rows": rows, "summary": summarise(rows), "observe_truth_median_ms": 1000 * float(np.median(observe))}


def summarise(rows: list[dict]) -> dict:
    out = {}
    for group in ("training", "coordination", "all"):
        for kind in KINDS:
            sel = [r for r in rows if r["kind"] == kind and (group == "all" or r["group"] == group)]
            if not sel:
                continue
            s = {"n": len(sel), "median_ms": 1000 * float(np.median([r["cpu_s"] for r in sel])),
                 "mean_ms": 1000 * float(np.mean([r["cpu_s"] for r in sel])),
                 "median_wall_ms": 1000 * float(np.median([r["wall_s"] for r in sel])),
                 "median_steps": float(np.median([r["steps"] for r in sel])),
                 "ms_per_step": 1000 * float(np.sum([r["cpu_s"] for r in sel]) / max(1, np.sum([r["steps"] for r in sel])))}
            if "held_target" in sel[0]:
                s["held_target_rate"] = float(np.mean([r["held_target"] for r in sel]))
                s["held_rate"] = float(np.mean([r["held"] for r in sel]))
            if "moved_m" in sel[0]:
                s["moved_something_rate"] = float(np.mean([r["moved_m"] > 0.005 for r in sel]))
                s["median_moved_m"] = float(np.median([r["moved_m"] for r in sel]))
                s["median_moved_target_m"] = float(np.median([r["moved_target_m"] for r in sel]))
            out[f"{group}/{kind}"] = s
    return out


def breakdown(states, pushes: int, grasps: int) -> dict:
    """Steps and CPU time per phase of the tries on some scene states ('outermost/innermost' sim functions)."""
    counts = {"grasp_try": Counter(), "push_try": Counter()}
    seconds = {"grasp_try": Counter(), "push_try": Counter()}
    tries = Counter()
    for _, file, seed in states:
        scene = load_scene(file)
        with TabletopEnv() as env:
            obs, _, policy = _loaded(env, scene, np.random.default_rng(seed))
            depth = obs.heightmaps.depth
            counter = StepCounter(env, phases=True)
            for kind, cands, fn in (("grasp_try", policy.grasp_candidates(depth)[:grasps], grasp_try),
                                    ("push_try", policy.push_candidates(obs)[:pushes], push_try)):
                counter.phases.clear()
                counter.seconds.clear()
                for cand in cands:
                    fn(env, cand.action, depth)
                tries[kind] += len(cands)
                counts[kind].update(counter.phases)
                seconds[kind].update(counter.seconds)
    return {"scenes": [f"{Path(f).stem}/{seed}" for _, f, seed in states],
            **{kind: {label: {"steps_per_try": counts[kind][label] / max(1, tries[kind]),
                              "ms_per_try": 1000 * seconds[kind][label] / max(1, tries[kind]),
                              "ms_per_step": 1000 * seconds[kind][label] / max(1, counts[kind][label])}
                      for label in counts[kind]} for kind in counts}}


def step_cost(states, steps: int = 240) -> list[dict]:
    """CPU ms of one step at rest against objects, contacts, convex parts and solver settings."""
    rows = []
    for group, file, seed in states:
        scene = load_scene(file)
        with TabletopEnv() as env:
            env.load(scene, np.random.default_rng(seed), reference=False)
            p = env.p
            p.performCollisionDetection()
            contacts = p.getContactPoints()
            row = {"group": group, "scene": scene.name, "seed": seed, "objects": len(env.objects),
                   "contact_points": len(contacts), "contact_pairs": len({(c[1], c[2]) for c in contacts}),
                   "convex_parts": sum(len(p.getCollisionShapeData(b, -1)) for b in env.objects)}

            def cost(**params) -> float:
                if params:
                    p.setPhysicsEngineParameter(**params)
                state = p.saveState()
                t0 = time.process_time()
                for _ in range(steps):
                    p.stepSimulation()
                ms = 1000 * (time.process_time() - t0) / steps
                p.restoreState(stateId=state)
                p.removeState(state)
                return ms

            row["ms_per_step"] = cost()
            iterations = env.config.solver_iterations
            for it in (30, 10):
                row[f"ms_per_step_{it}_iterations"] = cost(numSolverIterations=it)
            p.setPhysicsEngineParameter(numSolverIterations=iterations)
            for b in list(env.objects):
                p.removeBody(b)
            row["ms_per_step_hand_only"] = cost()
            rows.append(row)
    return rows


def speedups(runs: dict) -> dict:
    """Ratios of the medians of the "before" and "after" runs (taken at different times: loads differ)."""
    if "before" not in runs or "after" not in runs:
        return {}
    b, a = runs["before"]["summary"], runs["after"]["summary"]
    return {key: {"before_ms": b[key]["median_ms"], "after_ms": a[key]["median_ms"],
                  "speedup": b[key]["median_ms"] / a[key]["median_ms"],
                  "before_steps": b[key]["median_steps"], "after_steps": a[key]["median_steps"]}
            for key in b if key in a and a[key]["median_ms"] > 0}


def _final_gap(a: dict, b: dict) -> float:
    """The largest distance (m) between where the same object ended in two runs (objects in both)."""
    common = set(a) & set(b)
    return max((float(np.linalg.norm(np.subtract(a[k], b[k]))) for k in common), default=0.0)


def interleaved(quick: bool, pushes: int, grasps: int, repeats: int, shift: float = 0.0002) -> dict:
    """Old motions (``SimConfig.every_step()``) and new ones (``SimConfig()``) on the same scene states, try by
    try in turn; the old ones shifted by ``shift`` (m, along x) give the outcome differences of chaos alone."""
    from iosg_cli.sim.env import SimConfig

    configs = {"old": SimConfig.every_step(), "new": SimConfig()}
    rows = []
    for group, file, seed in scene_states(quick):
        scene = load_scene(file)
        envs, cands = {}, {}
        for name, config in configs.items():
            env = TabletopEnv(config)
            obs, _, policy = _loaded(env, scene, np.random.default_rng(seed))
            StepCounter(env)
            envs[name] = (env, obs.heightmaps.depth)
            cands[name] = ([c.action for c in policy.grasp_candidates(obs.heightmaps.depth)[:grasps]],
                           [c.action for c in policy.push_candidates(obs)[:pushes]])
        if cands["old"] != cands["new"]:
            raise RuntimeError(f"{scene.name}: the two configurations loaded different scenes")
        base = {"group": group, "scene": scene.name, "seed": seed, "objects": len(envs["old"][0].objects)}
        for kind, actions, fn in (("grasp_try", cands["old"][0], grasp_try), ("push_try", cands["old"][1], push_try)):
            for k, action in enumerate(actions):
                out = {name: [] for name in configs}
                for _ in range(repeats):
                    for name in configs:
                        env, depth = envs[name]
                        out[name].append(fn(env, action, depth))
                env, depth = envs["old"]
                noise = fn(env, action, depth, shift)
                row = {**base, "kind": kind, "index": k}
                for name in configs:
                    row[f"{name}_ms"] = 1000 * float(np.median([r["cpu_s"] for r in out[name]]))
                    row[f"{name}_steps"] = out[name][0]["steps"]
                old, new = out["old"][0], out["new"][0]
                if kind == "grasp_try":
                    row.update(old_held_target=old["held_target"], new_held_target=new["held_target"],
                               noise_held_target=noise["held_target"])
                else:
                    row.update(old_moved_m=old["moved_m"], new_moved_m=new["moved_m"],
                               new_gap_m=_final_gap(old["final"], new["final"]),
                               noise_gap_m=_final_gap(old["final"], noise["final"]))
                rows.append(row)
        for env, _ in envs.values():
            env.close()
        for primitive in ("grasp", "push"):
            out = {name: [] for name in configs}
            for _ in range(repeats):
                for name, config in configs.items():
                    out[name].append(executed(scene, seed, primitive, 0, config))
            if not out["old"][0]:
                continue
            row = {**base, "kind": f"{primitive}_executed", "index": 0}
            for name in configs:
                row[f"{name}_ms"] = 1000 * float(np.median([r["cpu_s"] for r in out[name]]))
                row[f"{name}_steps"] = out[name][0]["steps"]
            old, new = out["old"][0], out["new"][0]
            row.update(old_held_target=old["held_target"], new_held_target=new["held_target"],
                       new_gap_m=_final_gap(old["final"], new["final"]))
            rows.append(row)
        last = [r for r in rows if r["scene"] == scene.name and r["seed"] == seed]
        print(f"{group:12s} {scene.name:20s} seed {seed}: "
              + ", ".join(f"{k} {np.median([r['old_ms'] for r in last if r['kind'] == k]):.0f} -> "
                          f"{np.median([r['new_ms'] for r in last if r['kind'] == k]):.0f} ms"
                          for k in KINDS if any(r["kind"] == k for r in last)), flush=True)
    summary = {}
    for group in ("training", "coordination", "all"):
        for kind in KINDS:
            sel = [r for r in rows if r["kind"] == kind and (group == "all" or r["group"] == group)]
            if not sel:
                continue
            ratio = [r["old_ms"] / r["new_ms"] for r in sel if r["new_ms"] > 0]
            s = {"n": len(sel), "old_median_ms": float(np.median([r["old_ms"] for r in sel])),
                 "new_median_ms": float(np.median([r["new_ms"] for r in sel])),
                 "speedup_median_of_ratios": float(np.median(ratio)),
                 "speedup_of_totals": float(sum(r["old_ms"] for r in sel) / sum(r["new_ms"] for r in sel)),
                 "old_median_steps": float(np.median([r["old_steps"] for r in sel])),
                 "new_median_steps": float(np.median([r["new_steps"] for r in sel]))}
            if "old_held_target" in sel[0]:
                s["old_held_target_rate"] = float(np.mean([r["old_held_target"] for r in sel]))
                s["new_held_target_rate"] = float(np.mean([r["new_held_target"] for r in sel]))
                s["held_target_differs_new"] = int(sum(r["old_held_target"] != r["new_held_target"] for r in sel))
                if "noise_held_target" in sel[0]:
                    s["held_target_differs_noise"] = int(sum(r["old_held_target"] != r["noise_held_target"] for r in sel))
            if "new_gap_m" in sel[0]:
                gaps = [r["new_gap_m"] for r in sel]
                s["final_gap_mm_new"] = {q: 1000 * float(np.quantile(gaps, v)) for q, v in (("median", 0.5), ("p75", 0.75), ("p90", 0.9))}
                if "noise_gap_m" in sel[0]:
                    gaps = [r["noise_gap_m"] for r in sel]
                    s["final_gap_mm_noise"] = {q: 1000 * float(np.quantile(gaps, v)) for q, v in (("median", 0.5), ("p75", 0.75), ("p90", 0.9))}
            summary[f"{group}/{kind}"] = s
    return {"machine": machine(), "repeats": repeats, "shift_m": shift, "rows": rows, "summary": summary}


def print_interleaved(summary: dict) -> None:
    print(f"{'scenes/kind':28s} {'n':>3s} {'old ms':>7s} {'new ms':>7s} {'speedup':>8s} {'steps':>10s}  outcomes "
          "(new vs old; noise: old shifted 0.2 mm vs old)")
    for key, s in summary.items():
        if "final_gap_mm_new" in s and "held_target_differs_noise" not in s:
            g = s["final_gap_mm_new"]
            outcome = f"final positions differ: median {g['median']:.1f} / p90 {g['p90']:.1f} mm"
            if "final_gap_mm_noise" in s:
                n = s["final_gap_mm_noise"]
                outcome += f" (noise {n['median']:.1f} / {n['p90']:.1f} mm)"
            if "held_target_differs_new" in s:
                outcome = f"held target differs {s['held_target_differs_new']}/{s['n']}, " + outcome
        else:
            outcome = (f"held target {100 * s['old_held_target_rate']:.0f} % -> {100 * s['new_held_target_rate']:.0f} %, "
                       f"differs {s['held_target_differs_new']}/{s['n']} (noise {s.get('held_target_differs_noise', '-')})")
        print(f"{key:28s} {s['n']:3d} {s['old_median_ms']:7.0f} {s['new_median_ms']:7.0f} "
              f"{s['speedup_median_of_ratios']:7.2f}x {s['old_median_steps']:4.0f}->{s['new_median_steps']:<4.0f}  {outcome}")


def print_table(summary: dict, speedups: dict) -> None:
    print(f"{'scenes/kind':32s} {'n':>3s} {'median ms':>10s} {'steps':>6s} {'ms/step':>8s}  outcomes"
          + ("   speedup" if speedups else ""))
    for key, s in summary.items():
        outcome = (f"held target {100 * s['held_target_rate']:.0f} %" if "grasp" in key else
                   f"moved >5 mm {100 * s['moved_something_rate']:.0f} %, median {1000 * s['median_moved_m']:.0f} mm")
        extra = f"   {speedups[key]['speedup']:.2f}x" if key in speedups else ""
        print(f"{key:32s} {s['n']:3d} {s['median_ms']:10.0f} {s['median_steps']:6.0f} {s['ms_per_step']:8.2f}  "
              f"{outcome}{extra}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--label", default="after", help="name of this run in the JSON (e.g. before / after a change)")
    ap.add_argument("--out", default="benchmarks/results/motion.json")
    ap.add_argument("--pushes", type=int, default=6, help="push tries per scene state")
    ap.add_argument("--grasps", type=int, default=4, help="grasp tries per scene state")
    ap.add_argument("--quick", action="store_true", help="fewer scene states")
    ap.add_argument("--breakdown", action="store_true", help="also steps per phase and the cost of a step at rest")
    ap.add_argument("--compare", action="store_true",
                    help="every-step (SimConfig.every_step()) and default motions interleaved in this process, instead of a run")
    ap.add_argument("--repeats", type=int, default=2, help="with --compare: timings per try and configuration")
    ap.add_argument("--every-step", action="store_true", help="run with SimConfig.every_step() (every step of a motion simulated)")
    args = ap.parse_args()
    out = Path(args.out)
    report = json.loads(out.read_text()) if out.exists() else {}
    report.setdefault("runs", {})
    if args.compare:
        report["interleaved"] = interleaved(args.quick, args.pushes, args.grasps, args.repeats)
        atomic_write_json(out, report)
        print_interleaved(report["interleaved"]["summary"])
        print(f"wrote {out}")
        return
    t0 = time.perf_counter()
    config = None
    if args.every_step:
        from iosg_cli.sim.env import SimConfig

        config = SimConfig.every_step()
    run_report = {"machine": machine(), "quick": args.quick, "pushes": args.pushes, "grasps": args.grasps,
                  "config": "every-step" if args.every_step else "default", **run(args.quick, args.pushes, args.grasps, config)}
    if args.breakdown:
        run_report["breakdown"] = breakdown(scene_states(True), args.pushes, args.grasps)
        run_report["step_cost"] = step_cost(scene_states(True))
    run_report["machine"]["load_average_at_end"] = [round(x, 2) for x in os.getloadavg()]
    run_report["wall_s"] = time.perf_counter() - t0
    report["runs"][args.label] = run_report
    report["speedup"] = speedups(report["runs"])
    atomic_write_json(out, report)
    print_table(run_report["summary"], report["speedup"] if args.label == "after" else {})
    if args.breakdown:
        for kind in ("grasp_try", "push_try"):
            print(f"-- {kind} phases (per try, over {', '.join(run_report['breakdown']['scenes'])}):")
            for label, v in sorted(run_report["breakdown"][kind].items(), key=lambda kv: -kv[1]["ms_per_try"]):
                print(f"   {label:60s} {v['steps_per_try']:6.1f} steps {v['ms_per_try']:7.1f} ms  "
                      f"{v['ms_per_step']:.2f} ms/step")
        for row in run_report["step_cost"]:
            print(f"   step at rest {row['scene']:20s} {row['objects']:2d} objects {row['contact_points']:3d} contacts "
                  f"{row['convex_parts']:3d} parts: {row['ms_per_step']:.2f} ms (30 it {row['ms_per_step_30_iterations']:.2f}, "
                  f"10 it {row['ms_per_step_10_iterations']:.2f}, hand only {row['ms_per_step_hand_only']:.3f})")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
