"""The coordination half of IOSG and GTI: DQN Q-maps, domain features, the coordinator's push-or-grasp choice.

One decision: build s_t = (S, I, D) from the heightmaps, run the DQN over all K
rotations (both heads), take the best grasp pixel q_b and the best push, compute
the five domain features (q_g, q_p, r_b, n_b, c_g) and the crop m_t around q_b,
then grasp if the coordinator's confidence p_c >= tau, else push.

* ``iosg-coordinator`` (IOSG): f_a over the five features and m_t.
* ``gti-coordinator`` (GTI): an MLP over the five features only.

Both share the DQN (fed S from the similarity backend) and the features (the target mask for
r_b, n_b is S thresholded); they see only what a real robot has (heightmaps, S), and
``feedback`` tells them whether a grasp held something, for c_g.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from iosg_cli.models.bundle import BUNDLE_FOLDERS, check_bundle_parts
from iosg_cli.policy.base import POLICIES, TrialContext
from iosg_cli.policy.failure_memory import FailureMemory
from iosg_cli.types import Action, Observation, Primitive

DEFAULT_BUNDLE = "zoo:coordination-default"


@dataclass
class Decision:
    """Everything one decision computed (training records it; reports may show it)."""

    q_push: np.ndarray          # (K, H, W)
    q_grasp: np.ndarray         # (K, H, W)
    push: tuple[int, int, int]  # (r, i, j) of max Q_p
    grasp: tuple[int, int, int]  # (r, i, j) of max Q_g: the best grasp pixel q_b
    features: np.ndarray        # (5,) q_g, q_p, r_b, n_b, c_g
    crop: np.ndarray            # (61, 61) m_t
    target_mask: np.ndarray     # (H, W) bool, estimated from S
    p_c: float | None = None    # the coordinator's grasp confidence
    depth: np.ndarray | None = None   # the depth heightmap it was computed on (NaN -> 0)


def similarity_input(obs: Observation) -> np.ndarray:
    """The S heightmap the DQN sees (zeros without a similarity backend; NaN -> 0)."""
    shape = obs.heightmaps.depth.shape
    s = obs.similarity if obs.similarity is not None else np.zeros(shape, np.float32)
    return np.nan_to_num(np.asarray(s, np.float32), nan=0.0)


def best_index(q: np.ndarray, valid: np.ndarray | None = None) -> tuple[int, int, int]:
    """(r, i, j) of the largest finite value of a (K, H, W) map, only where ``valid`` ((H, W) or (K, H, W))
    if that leaves any pixel; ties go to the first index in (r, i, j) order.

    One arg-max over the candidates without full-size copies; NaN or inf among them (NumPy's arg-max would
    pick a NaN) or no finite candidate falls back to masked copies.
    """
    q = np.asarray(q)
    if q.ndim != 3:
        raise ValueError(f"Q-map must have shape (K, H, W), got {q.shape}")
    k, h, w = q.shape
    if valid is not None and valid.any():
        if valid.ndim == 2:
            pixels = np.flatnonzero(valid)
            candidates = q.reshape(k, h * w)[:, pixels]
            flat = int(np.argmax(candidates))
            if np.isfinite(candidates.flat[flat]):
                r, t = divmod(flat, pixels.size)
                return (r, *map(int, divmod(int(pixels[t]), w)))
        else:
            cells = np.flatnonzero(valid)
            candidates = q.reshape(-1)[cells]
            flat = int(np.argmax(candidates))
            if np.isfinite(candidates[flat]):
                return tuple(int(v) for v in np.unravel_index(int(cells[flat]), q.shape))
    else:
        flat = int(np.argmax(q))
        if np.isfinite(q.flat[flat]):
            return tuple(int(v) for v in np.unravel_index(flat, q.shape))
    values = np.where(np.isfinite(q), q, -np.inf)          # NaN or inf among the candidates: mask them
    if valid is not None and valid.any():
        values = np.where(valid if valid.ndim == 3 else valid[None], values, -np.inf)
    return tuple(int(v) for v in np.unravel_index(int(np.argmax(values)), q.shape))


def decide(dqn, obs: Observation, c_g: int, coordinator=None, mask_threshold: float = 0.5,
           device: str | None = None, memory: FailureMemory | None = None) -> Decision:
    """Q-maps, q_b, the five features, m_t and (with a coordinator) p_c for one observation.

    The target mask for r_b and n_b is S thresholded at ``mask_threshold`` (the region of highest
    mean S), as in GTI; both coordinators see the same features and differ in m_t and the classifier.
    With a ``memory``, the argmax of each head skips the motions that just failed on this scene (a
    grasp falls back to any occupied pixel, then to any pixel, only when nothing else is left).
    """
    from iosg_cli.models.coordinator.features import features_from_maps, grasp_crop
    from iosg_cli.models.dqn import build_state

    hms = obs.heightmaps
    depth = np.nan_to_num(hms.depth.astype(np.float32), nan=0.0)
    s = similarity_input(obs)
    q_push, q_grasp = dqn.q_maps(build_state(hms.color, depth, s), device=device)
    K = q_grasp.shape[0]
    grasp_ok, push_ok = depth > 0.01, None
    if memory is not None:
        allowed = memory.allowed(Primitive.GRASP, q_grasp.shape)
        narrowed = grasp_ok[None] & allowed if allowed is not None else None
        if narrowed is not None and narrowed.any():
            grasp_ok = narrowed
        push_ok = memory.allowed(Primitive.PUSH, q_push.shape)
    grasp, push = best_index(q_grasp, grasp_ok), best_index(q_push, push_ok)
    features, mask = features_from_maps(float(q_grasp[grasp]), float(q_push[push]), s, depth, c_g, mask_threshold)
    crop = grasp_crop(depth, grasp[1], grasp[2], grasp[0] * 2.0 * np.pi / K)
    p_c = float(coordinator.confidence(features, crop)) if coordinator is not None else None
    return Decision(q_push, q_grasp, push, grasp, features, crop, mask, p_c, depth)


def grasp_sample(d: Decision, r: int, i: int, j: int) -> tuple[np.ndarray, np.ndarray]:
    """(features, m_t) of the grasp actually executed at (r, i, j): its own q_g and crop."""
    from iosg_cli.models.coordinator.features import grasp_crop

    if (r, i, j) == d.grasp:
        return d.features, d.crop
    K = d.q_grasp.shape[0]
    features = d.features.copy()
    features[0] = float(d.q_grasp[r, i, j])
    return features, grasp_crop(d.depth, i, j, r * 2.0 * np.pi / K)


def failed_grasps(c_g: int, result) -> int:
    """c_g after a motion: consecutive grasps that held nothing (what the gripper tells a real robot);
    a push, or a grasp that holds an object, starts the count again."""
    if result.action.primitive == Primitive.GRASP and result.grasped is None:
        return c_g + 1
    return 0


def resolve_bundle(model: str | Path | None) -> Path:
    """A folder holding dqn/ (and coordinator/, gti-coordinator/): a run, a checkpoint folder, or zoo:NAME;
    each part's type and variant checked against its folder."""
    from iosg_cli.errors import IosgError
    from iosg_cli.models.checkpoint import run_checkpoint
    from iosg_cli.zoo.resolve import resolve_model

    folder = run_checkpoint(Path(resolve_model(str(model) if model else DEFAULT_BUNDLE)))
    if not (folder / "dqn").is_dir():
        raise IosgError("no dqn/ checkpoint found", source=str(folder),
                        fix="give a train-dqn run folder, one of its checkpoints/<iteration>/ folders, or a zoo name "
                            "such as zoo:coordination-default")
    check_bundle_parts(folder)
    return folder


def load_bundle(model: str | Path | None, coordinator: str | None = "coordinator", device: str | None = None):
    """(dqn, coordinator model or None) from a bundle folder; models in eval mode on ``device``."""
    from iosg_cli.errors import IosgError
    from iosg_cli.models.checkpoint import load_checkpoint
    from iosg_cli.models.coordinator import CoordinatorModel
    from iosg_cli.models.dqn import DQNModel

    folder = resolve_bundle(model)
    dqn = load_checkpoint(folder / "dqn", "iosg-dqn", DQNModel)
    coord = None
    if coordinator is not None:
        if not (folder / coordinator).is_dir():
            raise IosgError(f"no {coordinator}/ checkpoint in the bundle", source=str(folder),
                            fix="train the coordinators (iosg train-dqn through stage 2, or iosg train-classifiers)")
        coord = load_checkpoint(folder / coordinator, "iosg-coordinator", CoordinatorModel)
    if device:
        dqn.to(device)
        if coord is not None:
            coord.to(device)
    return dqn, coord


def check_tau(tau, source: str = "tau") -> float | None:
    """``tau`` as a float if it is a number in [0, 1] (grasp iff p_c >= tau); None stays None."""
    from iosg_cli.errors import IosgError

    if tau is None:
        return None
    number = isinstance(tau, (int, float, np.integer, np.floating)) and not isinstance(tau, bool)
    if not number or not 0.0 <= tau <= 1.0:
        raise IosgError(f"the grasp threshold must be a number from 0 to 1, got {tau!r}", source=source,
                        fix=f"give {source} a value in [0, 1] (grasp iff p_c >= tau), or leave it out for the "
                            "threshold chosen by ROC")
    return float(tau)


class CoordinatorPolicy:
    """DQN + a coordinator: grasp at max Q_g if p_c >= tau, else push at max Q_p."""

    privileged = False

    def __init__(self, name: str, coordinator_folder: str, mask_threshold: float = 0.5, model: str | None = None,
                 tau: float | None = None, device: str | None = None, avoid_failed: bool = True):
        self.name = name
        tau = check_tau(tau)
        self.dqn, self.coordinator = load_bundle(model, coordinator_folder, device)
        chosen = getattr(getattr(self.coordinator, "config", None), "tau", None)
        self.tau = float(tau if tau is not None else (chosen if chosen is not None else 0.5))
        self.mask_threshold = mask_threshold
        self.device = device
        self.c_g = 0
        self.last: Decision | None = None
        self.K = self.dqn.config.num_rotations
        self.memory = FailureMemory() if avoid_failed else None

    def reset(self, context: TrialContext) -> None:
        self.c_g = 0
        self.last = None
        if self.memory is not None:
            self.memory.reset()

    def act(self, obs: Observation) -> Action:
        if self.memory is not None:
            self.memory.observe(obs.heightmaps.depth)
        d = decide(self.dqn, obs, self.c_g, self.coordinator, self.mask_threshold, device=self.device,
                   memory=self.memory)
        self.last = d
        if d.p_c is not None and d.p_c >= self.tau:
            action = Action(Primitive.GRASP, *d.grasp, self.K)
        else:
            action = Action(Primitive.PUSH, *d.push, self.K)
        if self.memory is not None:
            self.memory.acted(action, d.depth)
        return action

    def feedback(self, result) -> None:
        self.c_g = failed_grasps(self.c_g, result)
        if self.memory is not None:
            self.memory.outcome(result.grasped is not None)

    def decision_info(self) -> dict:
        d = self.last
        if d is None:
            return {}
        return {"p_c": round(float(d.p_c), 4) if d.p_c is not None else None, "q_g": round(float(d.features[0]), 4),
                "q_p": round(float(d.features[1]), 4)}


def _make_iosg(model: str | None = None, tau: float | None = None, device: str | None = None, threshold: float = 0.5,
               avoid_failed: bool = True):
    """IOSG: f_a over the five features and m_t."""
    return CoordinatorPolicy("iosg-coordinator", BUNDLE_FOLDERS["iosg"], float(threshold), model, tau, device,
                             avoid_failed)


def _make_gti(model: str | None = None, tau: float | None = None, device: str | None = None, threshold: float = 0.5,
              avoid_failed: bool = True):
    """GTI: the five-feature classifier."""
    return CoordinatorPolicy("gti-coordinator", BUNDLE_FOLDERS["gti"], float(threshold), model, tau, device,
                             avoid_failed)


for _name, _factory in (("iosg-coordinator", _make_iosg), ("gti-coordinator", _make_gti)):
    _factory.learned = True                 # takes --model; reads S (default backend below)
    _factory.default_similarity = "tsn"
    POLICIES.register(_name)(_factory)
