"""The trial runner: scenes x trials, serial or in parallel processes, same results either way.

Each trial gets its own simulator client and a seed derived from
(seed, scene name, trial index) only, so the worker that runs it and the order
of scenes never change its result.
"""

from __future__ import annotations

import time
import zlib
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from iosg_cli.scene.loader import load_scene


@dataclass(frozen=True)
class EvalConfig:
    policy: str = "heuristic"
    trials: int = 5
    seed: int = 0
    workers: int = 1
    record_dir: str | None = None
    max_motions: int | None = None      # overrides the scenes' limits
    policy_options: tuple = ()          # (key, value) pairs passed to the policy factory
    similarity: str | None = None       # fill Observation.similarity with this backend's S heightmap
    segmenter: str = "depth"            # the segmenter used with ``similarity``
    model: str | None = None            # checkpoint for a model-based similarity backend (path or zoo:NAME)


@dataclass
class TrialResult:
    scene: str
    file: str
    task: str
    trial: int
    seed: int
    success: bool
    motions: int
    valid: bool
    reason: str
    n_cluster: int
    limit: int
    seconds: float
    grasps: int = 0
    pushes: int = 0
    anomalies: list = field(default_factory=list)
    steps: list = field(default_factory=list)


def trial_seed(seed: int, scene_name: str, trial: int) -> int:
    """A seed that depends only on the run seed, the scene's name and the trial index."""
    return int(np.random.SeedSequence([seed, zlib.crc32(scene_name.encode()), trial]).generate_state(1)[0])


def run_trial(scene_file: str, trial: int, config: EvalConfig) -> TrialResult:
    """Load the scene, run the policy until the task ends, return what happened."""
    from iosg_cli.evaluation.record import write_step
    from iosg_cli.policy import TrialContext, make_policy
    from iosg_cli.sim.env import TabletopEnv
    from iosg_cli.tasks import make_task
    from iosg_cli.tasks.rewards import scene_features

    started = time.perf_counter()
    scene = load_scene(scene_file)
    if config.max_motions is not None:
        scene.max_motions = config.max_motions
    seed = trial_seed(config.seed, scene.name, trial)
    rng = np.random.default_rng(seed)
    policy = make_policy(config.policy, **dict(config.policy_options))
    record = Path(config.record_dir) / scene.name / f"trial_{trial:03d}" if config.record_dir else None
    perceive = _perception(config)
    with TabletopEnv() as env:
        report = env.load(scene, rng)
        obs = perceive(env.observe())
        task = make_task(scene)
        state = task.start(obs)
        result = TrialResult(scene.name, str(scene_file), scene.task, trial, seed, False, 0, report.valid,
                             "", state.n_cluster, state.limit, 0.0,
                             anomalies=[a.to_dict() for a in report.anomalies])
        if not report.valid:
            result.reason = "invalid scene: " + ", ".join(a.kind for a in report.anomalies)
            result.seconds = time.perf_counter() - started
            return result
        policy.reset(TrialContext(scene.name, scene.task, state.limit, rng, 16,
                                  simulator=env if getattr(policy, "privileged", False) else None))
        after = scene_features(obs.truth, obs.heightmaps.depth)
        while not state.done:
            action = policy.act(obs)
            before = after                  # the features of the observation the policy just saw
            if record is not None:
                write_step(record, state.motions, obs, action, env.config.primitives.push_length)
            step = env.step(action, obs.heightmaps.depth)
            obs = perceive(env.observe())
            after = scene_features(obs.truth, obs.heightmaps.depth)
            state = task.update(state, obs, step)
            result.grasps += action.primitive.value == "grasp"
            result.pushes += action.primitive.value == "push"
            result.anomalies.extend(a.to_dict() for a in step.anomalies)
            result.steps.append({"action": action.to_dict(), "grasped": step.grasped,
                                 "grasped_target": step.grasped_target,
                                 "visible_target_px": after.visible_px, "border_occupancy": round(after.r_b, 4),
                                 "objects_on_target": after.on_top, "visible_before": before.visible_px})
        if record is not None:
            write_step(record, state.motions, obs, None, env.config.primitives.push_length)
        result.success, result.motions, result.reason = state.success, state.motions, state.reason
        result.valid = not state.reason.startswith("invalid")
    result.seconds = time.perf_counter() - started
    return result


def _perception(config: EvalConfig):
    """A function adding the similarity heightmap to observations (identity without --similarity)."""
    if not config.similarity:
        return lambda obs: obs
    from iosg_cli.perception import SEGMENTERS, SIMILARITY
    from iosg_cli.perception.pipeline import observation_reference, similarity_map

    options = {"model": config.model} if config.model else {}
    segmenter, similarity = SEGMENTERS.create(config.segmenter), SIMILARITY.create(config.similarity, **options)

    def perceive(obs):
        if obs.reference_view is not None and obs.reference_view.mask.any():
            obs.similarity = similarity_map(obs, observation_reference(obs), segmenter, similarity).heightmap
        return obs

    return perceive


def _run_job(job):
    return run_trial(*job)


def _worker_init():
    from iosg_cli.sim.client import mute_native_stdout

    mute_native_stdout()


def run_evaluation(scene_files: list[Path], config: EvalConfig,
                   progress: Callable[[TrialResult], None] | None = None) -> list[TrialResult]:
    """All trials of all scenes; results in (scene, trial) order whatever the worker count."""
    jobs = [(str(f), t, config) for f in scene_files for t in range(config.trials)]
    results: list[TrialResult] = []
    if config.workers <= 1:
        for job in jobs:
            res = _run_job(job)
            results.append(res)
            if progress:
                progress(res)
    else:
        import multiprocessing as mp

        with ProcessPoolExecutor(max_workers=config.workers, mp_context=mp.get_context("spawn"),
                                 initializer=_worker_init) as pool:
            for res in pool.map(_run_job, jobs):
                results.append(res)
                if progress:
                    progress(res)
    return results


def summarise(results: list[TrialResult], config: EvalConfig) -> dict:
    """The report: per case and overall success rate and mean motions (valid trials only)."""
    cases = []
    by_scene: dict[str, list[TrialResult]] = {}
    for r in results:
        by_scene.setdefault(r.file, []).append(r)

    def stats(rs: list[TrialResult]) -> dict:
        valid = [r for r in rs if r.valid]
        ok = [r for r in valid if r.success]
        return {
            "trials": len(rs),
            "valid_trials": len(valid),
            "invalid_trials": len(rs) - len(valid),
            "success_rate": (len(ok) / len(valid)) if valid else None,
            "mean_motions": (float(np.mean([r.motions for r in valid])) if valid else None),
            "mean_motions_success": (float(np.mean([r.motions for r in ok])) if ok else None),
        }

    for file, rs in by_scene.items():
        cases.append({"scene": rs[0].scene, "file": file, "task": rs[0].task, **stats(rs)})
    by_task = {}
    for task in sorted({r.task for r in results}):
        by_task[task] = stats([r for r in results if r.task == task])
    return {
        "policy": config.policy,
        "seed": config.seed,
        "trials_per_case": config.trials,
        "workers": config.workers,
        "cases": cases,
        "by_task": by_task,
        "overall": stats(results),
        "trial_results": [asdict(r) for r in results],
    }
