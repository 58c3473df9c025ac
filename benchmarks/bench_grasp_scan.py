"""How sharp grasp outcomes are on packed targets, and the top-1 success a Q-map's resolution allows.

    python benchmarks/bench_grasp_scan.py [--layouts coordination-packed confusing-packed] [--count 40]
        [--seed 5151] [--stride 4] [--model training-runs/coordination-warm] [--out benchmarks/results/grasp_scan.json]

Cases are laid out as the training scenes' generators lay them out (the target among blocks in
contact), with seeds no training run uses (``--seed``, per case ``[seed, k]``). On each, every grasp
on a lattice over the visible target and a 3 px rim (every ``--stride``-th pixel, all 8 distinct jaw
angles) is tried in the simulator and undone. The report gives

* how many tries held the target, and in how many cases any did;
* the resolution ceiling (``iosg_cli.evaluation.grasp_scan``): the top-1 success of a map that knew
  the exact share of holding grasps within R pixels and T jaw angles of every grasp; R = 4 px is the
  8 mm of the CPU DQN's Q-map grid (its input pooled by 2, its decoder at 1/2 of that);
* with ``--model``, that model's Q_g on the same tries: AUC for "held the target" over all tries,
  and the expected success of its best scanned grasp in the graspable cases.

Writes the JSON summary and, beside it, the tries (``.npz``: case, r, i, j, held).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_motion import machine  # noqa: E402  (cores, Python, load)

from iosg_cli.evaluation.grasp_scan import expected_top1, local_rate_ceiling
from iosg_cli.evaluation.qmaps import ranking_auc
from iosg_cli.fileio import atomic_write_json, atomic_writer
from iosg_cli.scene.loader import load_scene
from iosg_cli.scene.shipped import resolve_shipped
from iosg_cli.sim.env import TabletopEnv
from iosg_cli.tasks.rewards import visible_target
from iosg_cli.tasks.tries import scan_grasps, simulated_tries

RADII_PX = (0, 4, 6, 8)
ROTATION_STEPS = (0, 1)


def scan_case(env, scene, rng, stride: int, num_rotations: int, decide_q=None) -> dict | None:
    """One case: reset, scan the visible target; the tries with outcomes (and the model's Q at them)."""
    obs = env.reset(scene, rng)
    report = env.load_report
    if report is not None and not report.valid:
        return None
    truth = env.truth()
    mask = visible_target(truth)
    actions = scan_grasps(mask, num_rotations, rng, stride, 3, 0)
    if not actions:
        return None
    q = decide_q(obs, truth) if decide_q else None
    outcomes = simulated_tries(env, [(a, "scan") for a in actions], obs.heightmaps.depth, truth)
    tries = np.array([(a.r, a.i, a.j) for a in actions], np.int64)
    held = np.array([o.held_target for o in outcomes], bool)
    case = {"tries": tries, "held": held, "visible_target_px": int(mask.sum())}
    if q is not None:      # a grasp at r is the one at r + K/2 (parallel jaws): the model acts on the better
        half = num_rotations // 2
        case["q"] = np.maximum(q[tries[:, 0], tries[:, 1], tries[:, 2]],
                               q[tries[:, 0] + half, tries[:, 1], tries[:, 2]]).astype(np.float32)
    return case


def model_scorer(model: str, similarity: str):
    """A function (obs, truth) -> Q_g (K, H, W) of a bundle's DQN, S from the depth segmenter + ``similarity``."""
    from iosg_cli.perception.pipeline import make_perceiver
    from iosg_cli.policy.coordinator import decide, load_bundle

    dqn, _ = load_bundle(model, None, "cpu")
    perceive = make_perceiver(similarity, "depth", None)

    def score(obs, truth):
        return decide(dqn, perceive(obs, truth), 0, None, device="cpu").q_grasp

    return score, dqn.config.num_rotations


def summarise(cases: list[dict], num_rotations: int) -> dict:
    states = [(c["tries"], c["held"]) for c in cases]
    out = {"cases": len(cases), "tries": int(sum(len(c["held"]) for c in cases)),
           "held": int(sum(int(c["held"].sum()) for c in cases)),
           "graspable_cases": int(sum(bool(c["held"].any()) for c in cases)),
           "ceiling": [local_rate_ceiling(states, r, t, num_rotations // 2) for t in ROTATION_STEPS for r in RADII_PX]}
    if cases and "q" in cases[0]:
        q = np.concatenate([c["q"] for c in cases])
        held = np.concatenate([c["held"] for c in cases])
        per = [ranking_auc(c["q"], c["held"]) for c in cases if c["held"].any() and not c["held"].all()]
        out["model"] = {"grasp_auc": ranking_auc(q, held),
                        "grasp_auc_per_case_mean": float(np.mean([a for a in per if a is not None])) if per else None,
                        "top1_success_graspable": float(np.mean([expected_top1(c["q"], c["held"]) for c in cases
                                                                 if c["held"].any()]))
                        if out["graspable_cases"] else None}
    return out


def main(argv=None) -> int:
    from rich.console import Console
    from rich.progress import Progress
    from rich.table import Table

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--layouts", nargs="+", default=["coordination-packed", "confusing-packed"],
                    help="training scenes with a generator (scenes/training names or YAML files)")
    ap.add_argument("--count", type=int, default=40)
    ap.add_argument("--seed", type=int, default=5151)
    ap.add_argument("--stride", type=int, default=4)
    ap.add_argument("--model", default=None, help="bundle whose Q_g is scored on the scans (a folder or zoo:NAME)")
    ap.add_argument("--similarity", default="tsn")
    ap.add_argument("--out", default="benchmarks/results/grasp_scan.json")
    args = ap.parse_args(argv)

    scenes = []
    for name in args.layouts:
        files = [name] if name.endswith(".yaml") else resolve_shipped(name)
        if not files:
            ap.error(f"--layouts: no training scene {name!r}; give a name from scenes/training or a YAML file")
        scenes.append(load_scene(files[0]))
    scorer, K = model_scorer(args.model, args.similarity) if args.model else (None, 16)
    cases, started = [], time.perf_counter()
    with TabletopEnv() as env, Progress() as progress:
        task = progress.add_task("scanning", total=args.count)
        for k in range(args.count):
            scene = scenes[k % len(scenes)]
            case = scan_case(env, scene, np.random.default_rng([args.seed, k]), args.stride, K, scorer)
            if case is not None:
                case.update(index=k, layout=scene.name)
                cases.append(case)
            progress.advance(task)
    summary = summarise(cases, K)
    report = {"settings": {"layouts": args.layouts, "count": args.count, "seed": args.seed, "stride_px": args.stride,
                           "margin_px": 3, "jaw_angles": K // 2, "model": args.model, "similarity": args.similarity},
              "machine": machine(),
              "seconds": round(time.perf_counter() - started, 1), **summary}
    out = Path(args.out)
    atomic_write_json(out, report)
    with atomic_writer(out.with_suffix(".npz")) as handle:
        np.savez_compressed(handle, case=np.concatenate([np.full(len(c["held"]), c["index"]) for c in cases]) if cases else [],
                 tries=np.concatenate([c["tries"] for c in cases]) if cases else np.zeros((0, 3), np.int64),
                 held=np.concatenate([c["held"] for c in cases]) if cases else np.zeros(0, bool))
    console = Console()
    table = Table(title=f"resolution ceiling: {summary['graspable_cases']} of {summary['cases']} cases graspable, "
                        f"{summary['held']} of {summary['tries']} tries held")
    table.add_column("neighbourhood")
    table.add_column("top-1 success", justify="right")
    for c in summary["ceiling"]:
        value = "-" if c["top1_success"] is None else f"{100 * c['top1_success']:.1f} %"
        table.add_row(f"{c['radius_px']:g} px, +-{c['rotation_steps']} jaw angles", value)
    if "model" in summary:
        m = summary["model"]
        table.add_row(f"model {args.model}: Q_g", "-" if m["top1_success_graspable"] is None
                      else f"{100 * m['top1_success_graspable']:.1f} % (AUC {m['grasp_auc']:.3f})")
    console.print(table)
    console.print(f"wrote {out} and {out.with_suffix('.npz')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
