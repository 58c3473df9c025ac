"""Quality of the `depth` segmenter against `oracle` on generated clutter.

    python benchmarks/bench_segmenter.py [--scenes 20] [--out benchmarks/results/segmenter.json]

For each scene (random drops of blocks and pybullet_data objects, and the
shipped test cases), instances are matched one-to-one by IoU >= 0.5; reported:
fraction of objects found, mean IoU of the matched, and how many predicted
segments are spurious. Also the segmenter's time per image.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from iosg_cli.fileio import atomic_write_json
from iosg_cli.perception.segmenters import DepthSegmenter, OracleSegmenter, match_instances
from iosg_cli.scene.loader import load_scene
from iosg_cli.scene.shipped import shipped_root, shipped_scene_files
from iosg_cli.sim.env import TabletopEnv


def evaluate(scenes, seeds):
    depth, oracle = DepthSegmenter(), OracleSegmenter()
    found = total = spurious = predicted = 0
    ious, times = [], []
    for scene, seed in zip(scenes, seeds):
        with TabletopEnv() as env:
            env.load(scene, np.random.default_rng(seed), reference=False)
            obs = env.observe()
            gt = env.truth()
        t0 = time.perf_counter()
        pred = depth.segment(obs.rgb, obs.depth, obs.camera)
        times.append(time.perf_counter() - t0)
        truth = oracle.segment(obs.rgb, obs.depth, obs.camera, gt)
        matches = match_instances(pred, truth, 0.5)
        found += len(matches)
        total += len(truth)
        predicted += len(pred)
        spurious += len(pred) - len(matches)
        ious += [m[2] for m in matches]
    return {"scenes": len(scenes), "objects": total, "found_fraction": found / max(total, 1),
            "mean_iou_matched": float(np.mean(ious)) if ious else None, "predicted": predicted,
            "spurious_fraction": spurious / max(predicted, 1), "ms_per_image": 1000 * float(np.mean(times))}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", type=int, default=20)
    ap.add_argument("--out", default="benchmarks/results/segmenter.json")
    args = ap.parse_args()
    clutter = [load_scene(shipped_root() / "training" / name) for name in ("blocks-10.yaml", "mixed-objects.yaml")]
    random_scenes = [clutter[k % 2] for k in range(args.scenes)]
    report = {"random clutter (training generators)": evaluate(random_scenes, range(args.scenes))}
    cases = [load_scene(f) for f in shipped_scene_files()]
    report["shipped test cases"] = evaluate(cases, [0] * len(cases))
    atomic_write_json(args.out, report)
    print(report)


if __name__ == "__main__":
    main()
