"""Scene-level matching: the true target's rank among the depth segmenter's segments, scored by the TSN.

    python benchmarks/bench_similarity.py [--model zoo:tsn-default] [--trials 10] [--groups household confusing]

Runs ``iosg eval-similarity``'s library code on the shipped scene groups and writes
benchmarks/results/similarity.json (plus one PNG per scene under benchmarks/results/similarity/).
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import torch

from iosg_cli.evaluation.similarity_eval import SimilarityEvalConfig, evaluate_similarity
from iosg_cli.fileio import atomic_write_json
from iosg_cli.scene.shipped import resolve_shipped


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", default=None)
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--groups", nargs="+", default=["household", "confusing"])
    ap.add_argument("--segmenter", default="depth")
    ap.add_argument("--similarity", default="tsn")
    ap.add_argument("--out", default="benchmarks/results/similarity.json")
    ap.add_argument("--pictures", default=None, help="Folder for one PNG per scene (default: none).")
    args = ap.parse_args()
    torch.set_num_threads(2)
    report = {"machine": {"cpus": os.cpu_count()}, "groups": {}}
    for group in args.groups:
        files = resolve_shipped(group)
        cfg = SimilarityEvalConfig(segmenter=args.segmenter, similarity=args.similarity, model=args.model,
                                   trials=args.trials, seed=args.seed)
        pictures = Path(args.pictures) / group if args.pictures else None
        if pictures:
            pictures.mkdir(parents=True, exist_ok=True)
        t0 = time.perf_counter()
        result = evaluate_similarity(files, cfg, pictures)
        result["seconds"] = time.perf_counter() - t0
        result.pop("trials")
        report["groups"][group] = result
        o = result["overall"]
        print(f"{group}: top-1 {100 * o['top1']:.1f} % over {o['ranked']} ranked trials, mean rank "
              f"{o['mean_rank']:.2f}, {o['hidden']} hidden, {o['no_target_segment']} without a target segment")
    ranked = sum(g["overall"]["ranked"] for g in report["groups"].values())
    credit = sum(g["overall"]["top1"] * g["overall"]["ranked"] for g in report["groups"].values())
    report["overall"] = {"ranked": ranked, "top1": credit / ranked if ranked else None}
    report["config"] = {"segmenter": args.segmenter, "similarity": args.similarity, "model": args.model or
                        "zoo:tsn-default", "trials": args.trials, "seed": args.seed}
    atomic_write_json(args.out, report)
    print(f"overall: top-1 {100 * report['overall']['top1']:.1f} % over {ranked} trials; wrote {args.out}")


if __name__ == "__main__":
    main()
