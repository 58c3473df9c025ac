"""How well a DQN's Q-maps rank grasps and pushes by what the simulator says they do (``iosg eval-qmaps``).

For each scene and trial (the same initial scene as ``iosg eval``'s trial of that index: the seed comes
from ``runner.trial_seed``), the simulator is reset and observed, S is filled in as ``eval`` does for
learned policies, and the DQN (with its coordinator, for p_c) decides. Then every candidate is tried
in the simulator and undone (``tasks.tries.simulated_tries``):

* source ``best``: the model's ``tries`` best distinct grasps (occupied pixels, at least
  ``min_distance_px`` apart); the first is the grasp the model would execute (q_b);
* source ``oracle``: the heuristic oracle's grasp candidates (from the target's true pose);
* source ``push``: the model's ``pushes`` best distinct pushes.

Each try carries the model's Q at its (r, i, j) of its head. The metrics (``qmap_metrics``) are the
ROC AUC of Q_g for "held the target" over all grasp tries, top-1 success (the executed grasp held the
target), the same over graspable states only (some try held the target), top-1 on the visible target
mask, and the ROC AUC of Q_p for "push reward > 0".

Library code (no typer): ``train-dqn`` calls ``evaluate_qmaps`` with its models already loaded.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from iosg_cli.errors import IosgError

@dataclass(frozen=True)
class QmapEvalConfig:
    trials: int = 1                     # states per scene (trial k: the initial scene of eval's trial k)
    seed: int = 0                       # run seed, as ``iosg eval --seed``
    tries: int = 8                      # the model's best distinct grasps tried per state
    pushes: int = 2                     # the model's best distinct pushes tried per state
    oracle_tries: int = 4               # the heuristic oracle's grasp candidates tried per state
    min_distance_px: int = 6            # distinct tries lie at least this far apart (heightmap pixels)
    similarity: str | None = "tsn"      # S backend (None: S = 0); "oracle" is fast and privileged
    segmenter: str = "depth"
    similarity_model: str | None = None  # checkpoint of a model-based similarity backend (path or zoo:NAME)
    coordinator: str | None = "coordinator"   # the bundle's coordinator folder for p_c (None: no p_c)
    device: str | None = None           # torch device of the DQN (None: where it is)
    workers: int = 1                    # local processes over the states (a bundle path is needed for > 1)
    pictures_dir: str | None = None     # one PNG per state: DIR/<scene>/trial_NNN.png

    def validate(self) -> "QmapEvalConfig":
        """Refuse what the states would refuse, naming the field and the fix."""
        for name, low in (("trials", 1), ("tries", 1), ("pushes", 0), ("oracle_tries", 0), ("min_distance_px", 0),
                          ("workers", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
                option = "--" + name.replace("_", "-")
                raise IosgError(f"{name} must be an integer of at least {low}, got {value!r}", source=option,
                                fix=f"give {option} {low} or more")
        if self.similarity:
            from iosg_cli.perception import SEGMENTERS, SIMILARITY

            SIMILARITY.get(self.similarity)
            SEGMENTERS.get(self.segmenter)
        return self


# ------------------------------------------------------------------ metrics

def ranking_auc(scores, labels) -> float | None:
    """ROC AUC of ``scores`` for binary ``labels`` (``evaluation.roc``); None with one class or no finite scores."""
    from iosg_cli.evaluation.roc import auc, roc_curve

    s = np.asarray(scores, np.float64).ravel()
    y = np.asarray(labels).astype(bool).ravel()
    keep = np.isfinite(s)
    s, y = s[keep], y[keep]
    if s.size < 2 or y.all() or not y.any():
        return None
    fpr, tpr, _ = roc_curve(s, y.astype(np.int64))
    return auc(fpr, tpr)


def _mean(values) -> float | None:
    values = list(values)
    return float(np.mean(values)) if values else None


def qmap_metrics(states: list[dict]) -> dict:
    """The metrics of a group of state records (``evaluate_state``'s): invalid states are not counted.

    Each state holds ``tries``: dicts with ``primitive`` (grasp / push), ``source`` (best, oracle,
    push), ``rank`` (0 = the model's top grasp), ``q``, ``held_target``, ``reward`` and ``on_target``.
    """
    valid = [s for s in states if s.get("valid", True)]
    grasps = [t for s in valid for t in s["tries"] if t["primitive"] == "grasp"]
    pushes = [t for s in valid for t in s["tries"] if t["primitive"] == "push"]
    tops = [_top(s) for s in valid]
    with_top = [(s, t) for s, t in zip(valid, tops) if t is not None]
    graspable = [(s, t) for s, t in with_top if any(g["held_target"] for g in s["tries"] if g["primitive"] == "grasp")]
    model = [t for t in grasps if t["source"] == "best"]
    oracle = [t for t in grasps if t["source"] == "oracle"]
    return {
        "states": len(valid),
        "invalid_states": len(states) - len(valid),
        "grasp_tries": len(grasps),
        "held": sum(bool(t["held_target"]) for t in grasps),
        "graspable_states": len(graspable),
        "push_tries": len(pushes),
        "push_positive": sum(t["reward"] > 0 for t in pushes),
        "grasp_auc": ranking_auc([t["q"] for t in grasps], [t["held_target"] for t in grasps]),
        "grasp_auc_model": ranking_auc([t["q"] for t in model], [t["held_target"] for t in model]),
        "top1_success": _mean(bool(t["held_target"]) for _, t in with_top),
        "top1_success_graspable": _mean(bool(t["held_target"]) for _, t in graspable),
        "top1_on_target": _mean(bool(t["on_target"]) for _, t in with_top),
        "topn_success": _mean(any(t["held_target"] for t in s["tries"] if t["source"] == "best") for s in valid),
        "oracle_success": (_mean(any(t["held_target"] for t in s["tries"] if t["source"] == "oracle")
                                 for s in valid if any(t["source"] == "oracle" for t in s["tries"]))
                           if oracle else None),
        "push_auc": ranking_auc([t["q"] for t in pushes], [t["reward"] > 0 for t in pushes]),
    }


def _top(state: dict) -> dict | None:
    """The model's top grasp try of a state (rank 0 of source best), or None."""
    return next((t for t in state["tries"] if t["source"] == "best" and t.get("rank") == 0), None)


# ------------------------------------------------------------------ one state

def _bundle_models(folder: str, coordinator: str | None, device: str | None):
    """(dqn, coordinator model or None) of a bundle folder; a checkpoint from before stage 2 has Q-maps only."""
    from iosg_cli.policy.coordinator import load_bundle

    if coordinator is not None and not (Path(folder) / coordinator).is_dir():
        coordinator = None
    return load_bundle(folder, coordinator, device)


def _perceiver(config: QmapEvalConfig):
    from iosg_cli.perception.pipeline import make_perceiver

    return make_perceiver(config.similarity, config.segmenter, config.similarity_model)


def candidate_tries(d, depth: np.ndarray, config: QmapEvalConfig, oracle_grasps=()) -> list[tuple]:
    """(Action, source, rank) for a decision ``d``: the model's distinct best grasps (the first is ``d.grasp``),
    the oracle's grasps as given, the model's distinct best pushes."""
    from iosg_cli.tasks.tries import distinct_best
    from iosg_cli.types import Action, Primitive

    K = d.q_grasp.shape[0]
    grasps = distinct_best(d.q_grasp, config.tries, config.min_distance_px, valid=depth > 0.01)
    top = tuple(int(v) for v in d.grasp)
    if grasps and grasps[0] != top and d.q_grasp[top] >= d.q_grasp[grasps[0]]:    # a tie: keep eval's q_b first
        grasps = [top] + [g for g in grasps[1:]
                          if (g[1] - top[1]) ** 2 + (g[2] - top[2]) ** 2 >= config.min_distance_px ** 2]
    out = [(Action(Primitive.GRASP, r, i, j, K), "best", k) for k, (r, i, j) in enumerate(grasps)]
    out += [(Action(Primitive.GRASP, a.r, a.i, a.j, K), "oracle", k) for k, a in enumerate(oracle_grasps)]
    pushes = distinct_best(d.q_push, config.pushes, config.min_distance_px) if config.pushes else []
    out += [(Action(Primitive.PUSH, r, i, j, K), "push", k) for k, (r, i, j) in enumerate(pushes)]
    return out


def evaluate_state(dqn, coordinator, scene_file: str | Path, trial: int, config: QmapEvalConfig,
                   perceive=None) -> dict:
    """One state: reset the scene as ``iosg eval``'s trial ``trial`` starts, decide, try the candidates, label them."""
    from iosg_cli.evaluation.runner import trial_seed
    from iosg_cli.policy.base import TrialContext
    from iosg_cli.policy.coordinator import decide
    from iosg_cli.policy.heuristic import HeuristicPolicy
    from iosg_cli.scene.loader import load_scene
    from iosg_cli.sim.env import TabletopEnv
    from iosg_cli.tasks.rewards import visible_target
    from iosg_cli.tasks.tries import simulated_tries

    started = time.perf_counter()
    scene = load_scene(scene_file)
    seed = trial_seed(config.seed, scene.name, trial)
    rng = np.random.default_rng(seed)
    perceive = perceive or _perceiver(config)
    record = {"scene": scene.name, "file": str(scene_file), "trial": int(trial), "seed": int(seed), "valid": True,
              "reason": "", "tries": []}
    K = int(dqn.config.num_rotations)
    with TabletopEnv() as env:
        obs = env.reset(scene, rng)
        report = env.load_report
        if report is not None and not report.valid:
            from iosg_cli.env import describe_anomalies

            record.update(valid=False, reason="invalid scene: " + describe_anomalies(report.anomalies),
                          seconds=time.perf_counter() - started)
            return record
        truth = env.truth()
        obs = perceive(obs, truth)
        d = decide(dqn, obs, 0, coordinator, device=config.device)
        depth = d.depth
        oracle = []
        if config.oracle_tries and env.target is not None:
            heuristic = HeuristicPolicy()
            heuristic.reset(TrialContext(scene.name, scene.task, int(scene.max_motions or 5), rng, K, simulator=env))
            oracle = [c.action for c in heuristic.grasp_candidates(depth)[: config.oracle_tries]]
        candidates = candidate_tries(d, depth, config, oracle)
        outcomes = simulated_tries(env, [(a, src) for a, src, _ in candidates], depth, truth)
        push_length_px = env.config.primitives.push_length / obs.workspace.resolution
    mask = visible_target(truth)
    for (action, source, rank), out in zip(candidates, outcomes):
        q = d.q_grasp if action.primitive.value == "grasp" else d.q_push
        entry = out.to_dict()
        entry.update(rank=int(rank), q=float(q[action.r, action.i, action.j]),
                     on_target=bool(mask[action.i, action.j]))
        record["tries"].append(entry)
    record.update(p_c=None if d.p_c is None else float(d.p_c), q_g=float(d.features[0]), q_p=float(d.features[1]),
                  grasp=list(map(int, d.grasp)), push=list(map(int, d.push)), visible_target_px=int(mask.sum()))
    if config.pictures_dir:
        from iosg_cli.fileio import safe_file_name, write_png

        name = Path(safe_file_name(scene.name)) / f"trial_{trial:03d}.png"
        write_png(Path(config.pictures_dir) / name, qmap_picture(obs.heightmaps.color, d.q_grasp, d.q_push,
                                                                 record["tries"], push_length_px,
                                                                 f"{scene.name} trial {trial}", d.p_c))
        record["picture"] = str(name)
    record["seconds"] = time.perf_counter() - started
    return record


# ------------------------------------------------------------------ pictures

def _heat(color: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, float, float]:
    """The colour heightmap with a (K, H, W) map's best rotation per pixel blended on as a heat map."""
    import cv2

    best = np.where(np.isfinite(q), q, np.nan).max(0) if np.isfinite(q).any() else np.zeros(q.shape[1:])
    best = np.nan_to_num(best, nan=float(np.nanmin(best)) if np.isfinite(best).any() else 0.0)
    low, high = float(best.min()), float(best.max())
    scaled = (best - low) / (high - low) if high > low else np.zeros_like(best)
    heat = cv2.cvtColor(cv2.applyColorMap((scaled * 255).astype(np.uint8), cv2.COLORMAP_JET), cv2.COLOR_BGR2RGB)
    blend = (0.45 * np.asarray(color, np.float32) + 0.55 * heat.astype(np.float32)).astype(np.uint8)
    return blend, low, high


def qmap_picture(color: np.ndarray, q_grasp: np.ndarray, q_push: np.ndarray, tries: list[dict],
                 push_length_px: float, title: str = "", p_c: float | None = None, scale: int = 2) -> np.ndarray:
    """RGB picture: Q_g (left) and Q_p (right), each its best rotation per pixel over the colour heightmap.

    Grasp tries: circles (the model's; the top one larger), squares (the oracle's); pushes: arrows.
    Green: held the target (a push: reward > 0); red: failed.
    """
    import cv2

    green, red, white, black = (40, 230, 40), (240, 40, 40), (255, 255, 255), (0, 0, 0)
    panels = []
    for head, q in (("grasp", q_grasp), ("push", q_push)):
        img, low, high = _heat(color, q)
        img = cv2.resize(img, (img.shape[1] * scale, img.shape[0] * scale), interpolation=cv2.INTER_NEAREST)
        for t in tries:
            if t["primitive"] != head:
                continue
            c = (int(t["j"] * scale + scale // 2), int(t["i"] * scale + scale // 2))
            ok = t["held_target"] if head == "grasp" else t["reward"] > 0
            colour = green if ok else red
            theta = t["r"] * 2.0 * math.pi / q.shape[0]
            dx, dy = math.cos(theta), math.sin(theta)
            if head == "push":
                end = (int(round(c[0] + dx * push_length_px * scale)), int(round(c[1] + dy * push_length_px * scale)))
                cv2.arrowedLine(img, c, end, black, 4, tipLength=0.2)
                cv2.arrowedLine(img, c, end, colour, 2, tipLength=0.2)
                cv2.circle(img, c, 4, white, -1)
                continue
            half = 8 * scale
            p0 = (int(round(c[0] - dx * half)), int(round(c[1] - dy * half)))
            p1 = (int(round(c[0] + dx * half)), int(round(c[1] + dy * half)))
            cv2.line(img, p0, p1, white, 1)
            if t["source"] == "oracle":                  # a black rim keeps red and green apart from the heat
                cv2.rectangle(img, (c[0] - 6, c[1] - 6), (c[0] + 6, c[1] + 6), black, 4)
                cv2.rectangle(img, (c[0] - 6, c[1] - 6), (c[0] + 6, c[1] + 6), colour, 2)
            else:
                radius = 7 if t.get("rank") == 0 else 4
                cv2.circle(img, c, radius + 2, black, -1)
                cv2.circle(img, c, radius, colour, -1)
                if t.get("rank") == 0:
                    cv2.circle(img, c, 2, white, -1)
        bar = np.full((22, img.shape[1], 3), 255, np.uint8)
        cv2.putText(bar, f"Q_{head[0]}  {low:.2f} .. {high:.2f}", (4, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45,
                    (0, 0, 0), 1, cv2.LINE_AA)
        panels.append(np.vstack([bar, img]))
    body = np.hstack([panels[0], np.full((panels[0].shape[0], 6, 3), 255, np.uint8), panels[1]])
    head = np.full((24, body.shape[1], 3), 255, np.uint8)
    text = title + (f"   p_c {p_c:.3f}" if p_c is not None else "") + \
        "   dot: model grasp (big: top), square: oracle, arrow: push; green held target / push reward > 0, red not"
    cv2.putText(head, text, (4, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (0, 0, 0), 1, cv2.LINE_AA)
    return np.vstack([head, body])


# ------------------------------------------------------------------ the run

def _scene_states(dqn, coordinator, scene_file: str, config: QmapEvalConfig, perceive, progress=None) -> list[dict]:
    """Every trial's state record of one scene."""
    states = []
    for trial in range(config.trials):
        states.append(evaluate_state(dqn, coordinator, scene_file, trial, config, perceive))
        if progress:
            progress(states[-1])
    return states


def _qmap_job(job, view):
    """One scene's states in a worker: the bundle's models and the perceiver loaded once for them."""
    scene_file, config, folder = job
    dqn, coordinator = _bundle_models(view.path(folder), config.coordinator, config.device)
    states = _scene_states(dqn, coordinator, view.path(scene_file), config, _perceiver(config))
    for record in states:
        record["file"] = scene_file
    return states


def _resolve(bundle):
    """(models or None, bundle folder or None, its name for the report)."""
    if isinstance(bundle, tuple):
        if len(bundle) != 2:
            raise ValueError("give the bundle as a path, zoo:NAME, or a (dqn, coordinator) pair")
        return bundle, None, "<loaded models>"
    if bundle is not None and hasattr(bundle, "q_maps"):
        return (bundle, None), None, "<loaded models>"
    from iosg_cli.policy.coordinator import DEFAULT_BUNDLE, resolve_bundle

    name = str(bundle) if bundle else DEFAULT_BUNDLE
    return None, resolve_bundle(name), name


def evaluate_qmaps(bundle, scene_files: list, config: QmapEvalConfig | None = None,
                   progress: Callable[[dict], None] | None = None) -> dict:
    """Q-map ranking metrics of a DQN bundle on ``scene_files`` x ``config.trials`` states.

    ``bundle``: a bundle path or ``zoo:NAME`` (None: zoo:coordination-default), loaded with its
    ``config.coordinator``; or models already loaded: a ``(dqn, coordinator or None)`` pair or a
    bare DQN (``train-dqn`` at its checkpoints), which run in this process (``workers`` must be 1).
    ``progress(state)`` hears of each state record as it is done. Returns the report:
    ``{"model", "settings", "overall", "scenes": {name: metrics}, "states": [records]}``; pictures
    (``config.pictures_dir``) are written as the states are done.
    """
    config = (config or QmapEvalConfig()).validate()
    files = [str(f) for f in scene_files]
    if not files:
        raise IosgError("no scenes to evaluate", source="scenes", fix="give scene files or folders")
    models, folder, name = _resolve(bundle)
    started = time.perf_counter()
    if models is not None and config.workers > 1:
        raise IosgError("models already loaded run in this process only", source="--workers",
                        fix="give the bundle as a folder to use several workers, or use workers=1")
    if models is None:                           # loaded here: a broken bundle is refused before any state
        models = _bundle_models(str(folder), config.coordinator, config.device)
    num_rotations = int(models[0].config.num_rotations)
    if config.workers == 1:
        perceive = _perceiver(config)
        states = [r for f in files for r in _scene_states(*models, f, config, perceive, progress)]
    else:
        from iosg_cli.parallel.executor import ExecutorConfig, make_executor

        def scene_done(k, records):
            for record in records:
                progress(record)

        jobs = [(f, config, str(folder)) for f in files]
        with make_executor(ExecutorConfig("local", config.workers)) as executor:
            states = [r for records in executor.map(_qmap_job, jobs, (), scene_done if progress else None)
                      for r in records]
    return build_report(states, config, name, folder, num_rotations, time.perf_counter() - started)


def build_report(states: list[dict], config: QmapEvalConfig, model: str, folder=None, num_rotations=None,
                 seconds: float | None = None) -> dict:
    """The report of a run's state records: overall and per-scene metrics, settings, the states themselves."""
    by_scene: dict[str, list[dict]] = {}
    files: dict[str, str] = {}
    for s in states:
        key = s["scene"]
        if files.setdefault(key, s["file"]) != s["file"]:   # two files with one scene name: name them by file
            key = s["file"]
        by_scene.setdefault(key, []).append(s)
    scenes = {key: {"file": group[0]["file"], **qmap_metrics(group)} for key, group in by_scene.items()}
    settings = asdict(config)
    settings["num_rotations"] = num_rotations
    return {"model": model, "model_folder": str(folder) if folder else None, "settings": settings,
            "overall": qmap_metrics(states), "scenes": scenes, "states": states,
            **({"seconds": seconds} if seconds is not None else {})}


__all__ = ["QmapEvalConfig", "evaluate_qmaps", "evaluate_state", "qmap_metrics", "ranking_auc",
           "qmap_picture", "candidate_tries", "build_report"]
