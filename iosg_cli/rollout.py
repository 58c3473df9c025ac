"""The one episode loop: observe -> perceive -> act -> step -> task update -> record.

``iosg eval`` (through ``evaluation.runner.run_trial``), experience collection in
``iosg train-dqn`` and ``iosg run-real`` all run episodes through ``rollout``. The
environment is anything implementing ``iosg_cli.env.Environment``; simulator ground
truth (``truth``, a ``TruthSource``) is optional and goes only to the task, to the
step records (for rewards and reports) and to privileged policies.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from iosg_cli.env import Environment, LoadReport, StepResult, TruthSource, describe_anomalies
from iosg_cli.types import DEFAULT_NUM_ROTATIONS, Action, GroundTruth, Observation

Perceive = Callable[[Observation, "GroundTruth | None"], Observation]


def no_perception(obs: Observation, truth: GroundTruth | None = None) -> Observation:
    """Leave the observation as it is (no similarity map)."""
    return obs


@dataclass
class Transition:
    """One motion of an episode, as ``on_step`` callbacks see it."""

    index: int                      # 0 for the first motion
    observation: Observation        # what the policy saw
    action: Action
    result: StepResult
    next_observation: Observation
    truth_before: GroundTruth | None
    truth_after: GroundTruth | None
    info: dict                      # the policy's decision_info()
    done: bool
    success: bool


@dataclass
class Episode:
    """What happened in one episode."""

    load_report: LoadReport | None
    success: bool = False
    motions: int = 0
    reason: str = ""
    n_cluster: int = 1
    limit: int = 0
    valid: bool = True
    grasps: int = 0
    pushes: int = 0
    anomalies: list = field(default_factory=list)       # anomaly dicts: loading first, then each motion
    steps: list = field(default_factory=list)           # one summary dict per motion
    lookahead_tries: int | None = None


def decision_info(policy) -> dict:
    """What a policy says about its last decision (``decision_info()``, e.g. its look-ahead tries), or {}."""
    report = getattr(policy, "decision_info", None)
    return dict(report()) if callable(report) else {}


def _features(truth: GroundTruth | None, obs: Observation):
    if truth is None:
        return None
    from iosg_cli.tasks.rewards import scene_features

    return scene_features(truth, obs.heightmaps.depth)


def rollout(env: Environment, scene, policy, task, *, seed: int | np.random.Generator,
            perceive: Perceive = no_perception, truth: TruthSource | None = None,
            num_rotations: int = DEFAULT_NUM_ROTATIONS, scene_name: str | None = None,
            on_step: Callable[[Transition], None] | None = None,
            on_observation: Callable[[int, Observation, Action | None], None] | None = None) -> Episode:
    """Run ``policy`` on ``scene`` in ``env`` until ``task`` says the episode is done.

    ``seed`` (or a Generator) drives the scene's per-trial noise and the policy's randomness.
    A privileged policy gets ``env`` as its simulator and needs ``truth``. ``on_step`` sees every
    transition (training collects experience there); ``on_observation(k, obs, action)`` sees each
    observation with the action taken on it (None for the last one), e.g. to write pictures.
    """
    from iosg_cli.policy import TrialContext

    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    privileged = bool(getattr(policy, "privileged", False))
    if privileged and truth is None:
        raise ValueError(f"policy {getattr(policy, 'name', policy)!r} is privileged: it needs the simulator's "
                         "truth interface, which this environment does not have")
    obs = env.reset(scene, rng)
    report = env.load_report
    gt = truth.truth() if truth is not None else None
    obs = perceive(obs, gt)
    state = task.start(obs, gt)
    episode = Episode(report, n_cluster=state.n_cluster, limit=state.limit,
                      anomalies=[a.to_dict() for a in (report.anomalies if report else [])])
    if report is not None and not report.valid:
        episode.valid, episode.reason = False, "invalid scene: " + describe_anomalies(report.anomalies)
        return episode
    policy.reset(TrialContext(scene_name or getattr(scene, "name", "scene"), getattr(scene, "task", "task"),
                              state.limit, rng, num_rotations, simulator=env if privileged else None))
    after = _features(gt, obs)
    step_reason = ""
    while not state.done:
        action = policy.act(obs)
        info = decision_info(policy)
        before, gt_before = after, gt
        if on_observation is not None:
            on_observation(state.motions, obs, action)
        result = env.step(action)
        feedback = getattr(policy, "feedback", None)
        if callable(feedback):          # what the robot knows after the motion (e.g. the grasp held the target)
            feedback(result)
        next_obs = env.observe()
        gt = truth.truth() if truth is not None else None
        next_obs = perceive(next_obs, gt)
        state = task.update(state, next_obs, result, gt)
        after = _features(gt, next_obs)
        episode.grasps += action.primitive.value == "grasp"
        episode.pushes += action.primitive.value == "push"
        episode.anomalies.extend(a.to_dict() for a in result.anomalies)
        summary = {"action": action.to_dict(), "grasped": result.grasped, "grasped_target": result.grasped_target}
        if after is not None:
            summary.update({"visible_target_px": after.visible_px, "border_occupancy": round(after.r_b, 4),
                            "objects_on_target": after.on_top, "visible_before": before.visible_px})
        if info:
            summary["decision"] = info        # the policy's decision_info(): look-ahead tries, p_c, ...
        episode.steps.append(summary)
        if "lookahead_tries" in info:
            episode.lookahead_tries = (episode.lookahead_tries or 0) + int(info["lookahead_tries"])
        if not result.valid:
            step_reason = f"invalid after motion {state.motions}: " + describe_anomalies(result.anomalies)
        if on_step is not None:
            on_step(Transition(state.motions - 1, obs, action, result, next_obs, gt_before, gt, info,
                               state.done, state.success))
        obs = next_obs
    if on_observation is not None:
        on_observation(state.motions, obs, None)
    episode.success, episode.motions = state.success, state.motions
    episode.valid = not state.reason.startswith("invalid")
    episode.reason = state.reason if (episode.valid or not step_reason) else step_reason
    return episode


__all__ = ["rollout", "Episode", "Transition", "Perceive", "no_perception", "decision_info"]
