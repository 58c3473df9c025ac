"""TSN scoring speed: 15 segments against one reference, on CPU threads.

    python benchmarks/bench_tsn.py [--model zoo/tsn-default] [--threads 2]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from iosg_cli.fileio import atomic_write_json
from iosg_cli.models.tsn import load_tsn
from iosg_cli.perception.crops import Crop


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", default=None)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--segments", type=int, default=15)
    ap.add_argument("--repeats", type=int, default=50)
    ap.add_argument("--out", default="benchmarks/results/tsn_speed.json")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    model = load_tsn(args.model)
    s = model.config.crop_size
    rng = np.random.default_rng(0)

    def crop():
        return Crop(rng.integers(0, 255, (s, s, 3), dtype=np.uint8), rng.uniform(-1, 1, (s, s)).astype(np.float32),
                    rng.random((s, s)) > 0.3)

    ref, segs = crop(), [crop() for _ in range(args.segments)]
    for _ in range(5):
        model.score_crops(ref, segs)
    times = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        model.score_crops(ref, segs)
        times.append(time.perf_counter() - t0)
    ref_emb = model.embed_reference(ref)
    cached = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        model.score_crops(ref, segs, ref_emb)
        cached.append(time.perf_counter() - t0)
    report = {"segments": args.segments, "threads": args.threads,
              "with_reference": {"ms_mean": 1000 * float(np.mean(times)), "ms_median": 1000 * float(np.median(times)),
                                 "ms_p90": 1000 * float(np.percentile(times, 90))},
              "reference_cached": {"ms_mean": 1000 * float(np.mean(cached)), "ms_median": 1000 * float(np.median(cached)),
                                   "ms_p90": 1000 * float(np.percentile(cached, 90))},
              "model": model.config.to_dict()}
    atomic_write_json(args.out, report)
    print(report)


if __name__ == "__main__":
    main()
