"""The trial runner: scenes x trials, serial, in parallel processes or on Ray, same results either way.

Each trial gets its own simulator client and a seed derived from
(seed, scene name, trial index) only, so the worker that runs it and the order
of scenes never change its result.

The parallel back ends are ``iosg_cli.parallel``'s executors. Local worker processes end with their parent: SIGINT and SIGTERM stop the run in the
parent (``EvaluationInterrupted``) after the workers are terminated, and a
worker whose parent disappears (even by SIGKILL) exits on its own.
"""

from __future__ import annotations

import signal
import threading
import time
import zlib
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Callable

import numpy as np

from iosg_cli.env import describe_anomalies  # noqa: F401  (re-exported for reports)
from iosg_cli.scene.loader import load_scene
from iosg_cli.types import DEFAULT_NUM_ROTATIONS


@dataclass(frozen=True)
class EvalConfig:
    policy: str = "heuristic"
    trials: int = 5
    seed: int = 0
    workers: int = 1
    backend: str = "local"              # local processes or ray (iosg_cli.parallel)
    ray_address: str | None = None      # ray: None starts a local instance, 'auto' joins a running cluster
    record_dir: str | None = None
    max_motions: int | None = None      # overrides the scenes' limits
    policy_options: tuple = ()          # (key, value) pairs passed to the policy factory
    similarity: str | None = None       # fill Observation.similarity with this backend's S heightmap
    segmenter: str = "depth"            # the segmenter used with ``similarity``
    model: str | None = None            # checkpoint for a model-based similarity backend (path or zoo:NAME)
    num_rotations: int = DEFAULT_NUM_ROTATIONS   # K of the actions

    def validate(self) -> "EvalConfig":
        """Refuse before the first trial what each trial would refuse: a grasp threshold outside [0, 1]."""
        from iosg_cli.policy.coordinator import check_tau

        check_tau(dict(self.policy_options).get("tau"), "policy_options tau")
        return self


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
    lookahead_tries: int | None = None   # simulated tries of a privileged policy, all decisions together


class EvaluationInterrupted(BaseException):
    """The run was stopped by a signal (SIGTERM); the workers are already gone."""

    def __init__(self, signum: int):
        self.signum = signum
        super().__init__(f"stopped by {signal.Signals(signum).name}")


def trial_seed(seed: int, scene_name: str, trial: int) -> int:
    """A seed that depends only on the run seed, the scene's name and the trial index."""
    return int(np.random.SeedSequence([seed, zlib.crc32(scene_name.encode()), trial]).generate_state(1)[0])


def run_trial(scene_file: str, trial: int, config: EvalConfig) -> TrialResult:
    """Load the scene, run the policy until the task ends (``rollout``), return what happened."""
    from iosg_cli.evaluation.record import write_step
    from iosg_cli.perception.pipeline import make_perceiver
    from iosg_cli.policy import make_policy
    from iosg_cli.rollout import rollout
    from iosg_cli.sim.env import TabletopEnv
    from iosg_cli.tasks import make_task

    started = time.perf_counter()
    scene = load_scene(scene_file)
    if config.max_motions is not None:
        scene.max_motions = config.max_motions
    seed = trial_seed(config.seed, scene.name, trial)
    policy = make_policy(config.policy, **dict(config.policy_options))
    record = Path(config.record_dir) / scene.name / f"trial_{trial:03d}" if config.record_dir else None
    perceive = make_perceiver(config.similarity, config.segmenter, config.model)
    with TabletopEnv() as env:
        push_length = env.config.primitives.push_length
        on_observation = (None if record is None else
                          lambda k, obs, action: write_step(record, k, obs, action, push_length))
        episode = rollout(env, scene, policy, make_task(scene), seed=np.random.default_rng(seed), perceive=perceive,
                          truth=env, num_rotations=config.num_rotations, on_observation=on_observation)
    return TrialResult(scene.name, str(scene_file), scene.task, trial, seed, episode.success, episode.motions,
                       episode.valid, episode.reason, episode.n_cluster, episode.limit,
                       time.perf_counter() - started, grasps=episode.grasps, pushes=episode.pushes,
                       anomalies=episode.anomalies, steps=episode.steps, lookahead_tries=episode.lookahead_tries)


def _eval_job(job, view):
    """One trial wherever it runs: the driver's scene and model paths read through ``view``; the result
    names the driver's scene file, so that every back end reports the same."""
    scene_file, trial, config = job
    result = run_trial(view.path(scene_file), trial, _with_model_paths(config, view.path))
    result.file = scene_file
    return result


def _job_files(scene_files: list[Path], config: EvalConfig) -> list[Path]:
    """What remote workers need: the scenes with the files they name, and the models."""
    from iosg_cli.evaluation.inputs import scene_inputs

    files: list[Path] = []
    for f in scene_files:
        files += scene_inputs(f)
    models = [config.model, dict(config.policy_options).get("model")]
    return files + [Path(m) for m in models if m and Path(m).exists()]       # already absolute (driver_path)


def _with_model_paths(config: EvalConfig, path: Callable) -> EvalConfig:
    """``config`` with its model paths (the similarity model, the learned policy's) passed through ``path``."""
    return replace(config, model=path(config.model),
                   policy_options=tuple((k, path(v) if k == "model" else v) for k, v in config.policy_options))


@contextmanager
def signals_raise():
    """In the main thread, SIGTERM raises ``EvaluationInterrupted`` (SIGINT already raises KeyboardInterrupt)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        signal.signal(signum, signal.SIG_DFL)      # a second SIGTERM during the clean-up ends the process
        raise EvaluationInterrupted(signum)

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous if previous is not None else signal.SIG_DFL)


def run_evaluation(scene_files: list[Path], config: EvalConfig,
                   progress: Callable[[TrialResult], None] | None = None) -> list[TrialResult]:
    """All trials of all scenes; results in (scene, trial) order whatever the worker count.

    SIGTERM (and SIGINT) stop the run: workers are terminated before ``EvaluationInterrupted``
    (or KeyboardInterrupt) reaches the caller; no result is returned.
    """
    from iosg_cli.parallel.executor import ExecutorConfig, make_executor

    config.validate()
    executor_cfg = ExecutorConfig(config.backend, config.workers, config.ray_address).validate()
    if config.record_dir and executor_cfg.backend == "ray" and config.ray_address:
        from iosg_cli.errors import IosgError

        raise IosgError("step pictures are written by the workers, on their own nodes", source="--record",
                        fix="record with --backend local, or with Ray started here (no --ray-address)")
    from iosg_cli.parallel.shipping import driver_path

    run_config = _with_model_paths(config, driver_path)     # a worker has another working folder
    jobs = [(str(f), t, run_config) for f in scene_files for t in range(config.trials)]
    with signals_raise(), make_executor(executor_cfg) as executor:
        files = _job_files(scene_files, run_config) if executor.backend == "ray" else []
        results = executor.map(_eval_job, jobs, files, (lambda k, r: progress(r)) if progress else None)
    return results


def without_timings(results: list[TrialResult]) -> list[dict]:
    """The trials as dicts without their wall times (the only fields that differ between identical runs)."""
    rows = []
    for r in results:
        row = asdict(r)
        row.pop("seconds")
        for step in row["steps"]:
            step.pop("seconds", None)
        rows.append(row)
    return rows


def summarise(results: list[TrialResult], config: EvalConfig) -> dict:
    """The report: per case and overall success rate and mean motions (valid trials only)."""
    cases = []
    by_scene: dict[str, list[TrialResult]] = {}
    for r in results:
        by_scene.setdefault(r.file, []).append(r)

    def stats(rs: list[TrialResult]) -> dict:
        valid = [r for r in rs if r.valid]
        ok = [r for r in valid if r.success]
        counted = [r for r in rs if r.lookahead_tries is not None]
        decisions = sum(len(r.steps) for r in counted)
        return {
            "trials": len(rs),
            "valid_trials": len(valid),
            "invalid_trials": len(rs) - len(valid),
            "success_rate": (len(ok) / len(valid)) if valid else None,
            "mean_motions": (float(np.mean([r.motions for r in valid])) if valid else None),
            "mean_motions_success": (float(np.mean([r.motions for r in ok])) if ok else None),
            **({"lookahead_tries_per_decision": sum(r.lookahead_tries for r in counted) / decisions}
               if decisions else {}),
        }

    for file, rs in by_scene.items():
        invalid = [{"trial": r.trial, "reason": r.reason} for r in rs if not r.valid]
        cases.append({"scene": rs[0].scene, "file": file, "task": rs[0].task, **stats(rs), "invalid": invalid})
    by_task = {}
    for task in sorted({r.task for r in results}):
        by_task[task] = stats([r for r in results if r.task == task])
    return {
        "policy": config.policy,
        "seed": config.seed,
        "trials_per_case": config.trials,
        "workers": config.workers,
        "backend": config.backend,
        "policy_options": dict(config.policy_options),
        "similarity": config.similarity,
        "segmenter": config.segmenter if config.similarity else None,
        "cases": cases,
        "by_task": by_task,
        "overall": stats(results),
        "trial_results": [asdict(r) for r in results],
    }
