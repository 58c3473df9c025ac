"""``iosg train-dqn``: self-supervised push-grasp learning (VPG / GTI / IOSG), stages 1-3 of the paper.

Every iteration is one motion in the simulator, run through the shared ``rollout`` loop:
observe -> perceive (segment + similarity: S) -> the training policy acts -> step ->
label the reward from simulator truth (never shown to the policy) -> store the
transition in prioritised replay -> one TD update (Huber loss on the executed pixel and
rotation, gamma = 0.5, target network) -> record coordinator data for every grasp.

Stages (``dqn_config``): ``greedy`` (VPG: grasp if max Q_g > max Q_p, epsilon-greedy),
``grasp-only`` (collects coordinator data; f_a and the GTI classifier learn) and
``coordinator`` (f_a decides; DQN and f_a learn together).

Run folder: ``checkpoints/<iteration>/`` (a bundle: dqn/, coordinator/, gti-coordinator/, plus
the trainer's state: target network, optimisers, replay, RNGs) and ``last``; ``log.csv``;
``coordinator/part-*.npz``; ``curves.png``. Checkpoints are taken at episode ends, so a
resumed run repeats exactly what an uninterrupted one does.
"""

from __future__ import annotations

import csv
import io
import json
import time
from collections import deque
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from iosg_cli.errors import IosgError
from iosg_cli.fileio import atomic_write_json, atomic_write_text
from iosg_cli.models.bundle import BUNDLE_FOLDERS
from iosg_cli.train.dqn_config import DQNTrainConfig, StageConfig, training_scene_file
from iosg_cli.types import Action, Primitive

LOG_FIELDS = ("iteration", "stage", "episode", "primitive", "reward", "grasp_target", "loss", "epsilon", "p_c",
              "coordinator_loss", "seconds")
WINDOW = 200           # target-grasp success over the last 200 grasp attempts
MAX_EMPTY_EPISODES = 20   # episodes in a row without a motion before training gives up on the scene


@dataclass
class IterationRecord:
    iteration: int
    stage: str
    episode: int
    primitive: str
    reward: float
    grasp_target: int          # 1 when this grasp held the target (-1 for a push)
    loss: float
    epsilon: float
    p_c: float
    coordinator_loss: float
    seconds: float

    def row(self) -> dict:
        return {k: getattr(self, k) for k in LOG_FIELDS}


@dataclass
class StepData:
    """What one motion gives the learner (made where the motion ran: here, or in an actor)."""

    primitive: str
    reward: float
    p_c: float
    transitions: list = field(default_factory=list)     # (transition, initial priority or None: the max)
    oracle_grasps: list = field(default_factory=list)   # (features, m_t, label) of the oracle's simulated tries
    grasped_target: int = -1                            # 1 / 0 for a grasp, -1 for a push
    grasp: tuple | None = None                          # (features, m_t, label) of the executed grasp
    coord_hit: int | None = None                        # whether f_a's call (p_c >= tau) was right
    seconds: float | None = None                        # an actor's time for the motion (None: measured here)
    epsilon: float | None = None                        # an actor's epsilon (None: the schedule's)
    staged: tuple | None = None                         # (episode, motion) of transitions at the replay actor


def _rng_state(rng: np.random.Generator) -> dict:
    return rng.bit_generator.state


def _set_rng_state(rng: np.random.Generator, state: dict) -> None:
    rng.bit_generator.state = state


class TrainingPolicy:
    """Acts for the trainer: the DQN's Q-maps, epsilon-greedy by stage, the coordinator in stage 3."""

    name = "dqn-training"

    def __init__(self, trainer: "DQNTrainer"):
        self.t = trainer
        self.c_g = 0
        self.last = None
        self.oracle = None

    @property
    def privileged(self) -> bool:
        """Only in an ``oracle`` stage (warm start from the heuristic oracle's demonstrations)."""
        return self.t.stage.kind == "oracle"

    def reset(self, context) -> None:
        self.c_g, self.last = 0, None
        if self.privileged:
            from iosg_cli.policy.heuristic import HeuristicPolicy

            self.oracle = self.oracle or HeuristicPolicy()
            self.oracle.reset(context)

    def act(self, obs):
        from iosg_cli.policy.coordinator import decide

        t = self.t
        stage = t.stage
        coord = t.coordinators.get("iosg") if t.normalised else None     # p_c once f_a has started learning
        d = decide(t.model, obs, self.c_g, coord, device=t.device)
        self.last = d
        if stage.kind == "oracle":              # demonstrations: the oracle acts, the DQN learns off-policy
            return self.oracle.act(obs)
        eps = t.epsilon()
        rng = t.rng
        K = t.model.config.num_rotations
        if stage.kind == "grasp-only":
            primitive = Primitive.GRASP
        elif rng.random() < eps:
            primitive = Primitive.GRASP if rng.random() < 0.5 else Primitive.PUSH
        elif stage.kind == "coordinator" and d.p_c is not None:
            primitive = Primitive.GRASP if d.p_c >= t.config.coordinator.tau else Primitive.PUSH
        else:
            primitive = Primitive.GRASP if d.features[0] > d.features[1] else Primitive.PUSH
        scale = eps / stage.epsilon_start if stage.epsilon_start > 0 else 0.0
        u = rng.random()
        region = None
        if u < stage.target_location * scale:                      # explore where S sees the target
            region = d.target_mask
        elif u < (stage.target_location + stage.random_location) * scale:
            region = obs.heightmaps.depth > 0.01
        if region is not None:
            rows, cols = np.nonzero(region)
            if len(rows):
                k = int(rng.integers(len(rows)))
                return Action(primitive, int(rng.integers(K)), int(rows[k]), int(cols[k]), K)
        r, i, j = d.grasp if primitive == Primitive.GRASP else d.push
        return Action(primitive, r, i, j, K)

    def feedback(self, result) -> None:
        from iosg_cli.policy.coordinator import failed_grasps

        self.c_g = failed_grasps(self.c_g, result)


class DQNTrainer:
    """The training run: models, optimisers, replay, RNGs and the stage schedule, resumable exactly."""

    def __init__(self, run_dir: str | Path, config: DQNTrainConfig, seed: int = 0, device: str = "cpu",
                 progress: Callable[[IterationRecord, "DQNTrainer"], None] | None = None):
        from iosg_cli.models.dqn import DQNModel
        from iosg_cli.train.dqn_update import DQNUpdateConfig, make_optimizer
        from iosg_cli.train.replay import PrioritizedReplay

        self.run_dir = Path(run_dir)
        self.config = config
        self.seed = seed
        self.device = device
        self.progress = progress
        torch.manual_seed(seed)
        self.rng = np.random.default_rng(seed)
        self.model = DQNModel(**config.dqn).to(device)
        self.target = DQNModel(**config.dqn).to(device)
        self.target.load_state_dict(self.model.state_dict())
        self.update_cfg = DQNUpdateConfig(gamma=config.gamma, lr=config.lr, batch_size=config.batch_size,
                                          target_sync=config.target_sync, grasp_symmetry=config.grasp_symmetry,
                                          double_dqn=config.double_dqn, stored_future=config.stored_future)
        self.optimizer = make_optimizer(self.model, self.update_cfg)
        self.replay = PrioritizedReplay(config.replay_capacity, alpha=config.replay_alpha)
        self.coordinators: dict = {}
        self.coord_optimizers: dict = {}
        self.coord_samples = {"features": [], "crops": [], "labels": []}
        self.iteration = 0
        self.updates = 0                            # TD updates done (learner updates per second)
        self.epsilon_exponent = 1.0                 # an actor's: epsilon ** exponent (Ape-X's spread)
        self.actors = 0                             # 0: the serial loop; N: N actors and this learner
        self.saved_actors = None                    # the checkpoint's, once restored
        self.learner_seconds = 0.0                  # time the learner spent learning (actors' rounds apart)
        self.episode = 0
        self.stage_index = 0
        self.stage_start = 0
        self.last_checkpoint = 0
        self.grasp_window: deque = deque(maxlen=WINDOW)
        self.coord_window: deque = deque(maxlen=WINDOW)
        self.recorder = None
        self.normalised = False
        self._iteration_started = time.perf_counter()
        self._future_cache = None                   # (observation, value): oracle tries share their state's value
        self.wall_before = 0.0                      # wall seconds of earlier sessions of this run
        self._wall_start = time.perf_counter()

    # ------------------------------------------------------------ schedule
    @property
    def stage(self) -> StageConfig:
        return self.config.stages[self.stage_index]

    def epsilon(self) -> float:
        s = self.stage
        frac = min(1.0, (self.iteration - self.stage_start) / max(s.iterations, 1))
        value = s.epsilon_start + (s.epsilon_end - s.epsilon_start) * frac
        return value if self.epsilon_exponent == 1.0 else value ** self.epsilon_exponent

    @property
    def done(self) -> bool:
        return self.stage_index >= len(self.config.stages)

    # ------------------------------------------------------------ coordinator models
    def _ensure_coordinators(self) -> None:
        from iosg_cli.models.coordinator import CoordinatorModel

        for variant in ("iosg", "gti"):
            if variant not in self.coordinators:
                model = CoordinatorModel(variant=variant, tau=self.config.coordinator.tau).to(self.device)
                self.coordinators[variant] = model
                self.coord_optimizers[variant] = torch.optim.Adam(model.parameters(), lr=self.config.coordinator.lr)

    def _update_coordinators(self) -> float:
        """A few BCE steps of f_a and the GTI classifier on random recorded grasps."""
        cfg = self.config.coordinator
        n = len(self.coord_samples["labels"])
        if n < cfg.min_samples:
            return float("nan")
        self._ensure_coordinators()
        feats = np.stack(self.coord_samples["features"]).astype(np.float32)
        if not self.normalised:                  # normalisation fixed once, from the grasps recorded so far
            mean, std = feats.mean(0), feats.std(0) + 1e-3
            for model in self.coordinators.values():
                set_normalisation(model, mean, std)
            self.normalised = True
        losses = []
        for _ in range(cfg.steps_per_update):
            idx = self.rng.integers(n, size=min(cfg.batch_size, n))
            f = torch.from_numpy(feats[idx]).to(self.device)
            c = torch.from_numpy(np.stack([self.coord_samples["crops"][k] for k in idx]).astype(np.float32))
            c = c[:, None].to(self.device)
            y = torch.tensor([self.coord_samples["labels"][k] for k in idx], dtype=torch.float32, device=self.device)
            for variant, model in self.coordinators.items():
                model.train()
                logits = model(f, c if variant == "iosg" else None)
                loss = torch.nn.functional.binary_cross_entropy_with_logits(logits, y)
                self.coord_optimizers[variant].zero_grad()
                loss.backward()
                self.coord_optimizers[variant].step()
                model.eval()
                if variant == "iosg":
                    losses.append(float(loss.detach()))
        return float(np.mean(losses))

    # ------------------------------------------------------------ one transition
    def on_step(self, tr) -> None:
        """One motion of the serial loop: what it taught (``collect_step``), then learning from it (``learn_step``)."""
        self.learn_step(self.collect_step(tr))

    def collect_step(self, tr, initial_priorities: bool = False) -> StepData:
        """Everything the learner needs from one motion: transitions (and their priorities, for actors),
        coordinator samples and the log fields. Reads the models; changes nothing but the future cache."""
        from iosg_cli.policy.coordinator import grasp_sample
        from iosg_cli.tasks.rewards import label_reward

        policy: TrainingPolicy = self._policy
        d = policy.last
        stage = self.stage
        action = tr.action
        obs, nxt = tr.observation, tr.next_observation
        reward = label_reward("coordination", action, tr.result, tr.truth_before, tr.truth_after,
                              obs.heightmaps.depth, nxt.heightmaps.depth, obs.workspace,
                              self._push_length)
        done = bool(tr.result.grasped_target or (tr.truth_after is not None and tr.truth_after.target_id is None))
        data = StepData(primitive=action.primitive.value, reward=float(reward),
                        p_c=float(d.p_c) if d is not None and d.p_c is not None else float("nan"))
        if tr.result.valid:                      # a motion the simulator got wrong teaches nothing
            tr_dict = self._transition(obs, action, reward, nxt, done)
            data.transitions.append((tr_dict, self._priority(tr_dict, d) if initial_priorities else None))
        if stage.kind == "oracle" and tr.result.valid and policy.oracle is not None:
            self._add_oracle_tries(policy.oracle.grasp_tries, action, obs, d, tr.truth_before, data,
                                   initial_priorities)
        if action.primitive == Primitive.GRASP:
            data.grasped_target = int(tr.result.grasped_target)
            if d is not None and tr.result.valid:    # features and m_t of the grasp executed, with its label
                data.grasp = (*grasp_sample(d, action.r, action.i, action.j), data.grasped_target)
                if d.p_c is not None and (action.r, action.i, action.j) == d.grasp:
                    data.coord_hit = int((d.p_c >= self.config.coordinator.tau) == bool(data.grasped_target))
        return data

    def learn_step(self, data: StepData) -> None:
        """The learner's half of one motion: replay, TD updates, target sync, coordinator data and updates, log."""
        from iosg_cli.train.dqn_update import sync_target, td_step

        stage = self.stage
        if data.staged is not None:              # sent by an actor to the replay actor: taken in, in order
            self.replay.commit(data.staged)
        for transition, priority in data.transitions:
            self.replay.add(transition, priority)
        for features, crop, label in data.oracle_grasps:
            # recorded under the iteration this motion completes, like the executed grasp
            self._record_grasp(features, crop, label, self.iteration + 1)
        losses = []
        for _ in range(stage.updates if stage.learn_dqn else 0):
            if len(self.replay) < self.config.batch_size:
                break
            idx, batch, weights = self.replay.sample(self.config.batch_size, self.rng,
                                                     beta=self.update_cfg.per_beta)
            out = td_step(self.model, self.target, self.optimizer, batch, self.update_cfg, weights)
            losses.append(float(out["loss"]))
            if not (np.isfinite(losses[-1]) and np.isfinite(out["td_errors"]).all()):
                raise IosgError(f"the TD loss is not finite at iteration {self.iteration + 1}", source=str(self.run_dir),
                                fix="lower lr in the training config, or resume from an earlier checkpoint")
            self.replay.update_priorities(idx, out["td_errors"])
        loss = float(np.mean(losses)) if losses else float("nan")
        self.updates += len(losses)
        self.iteration += 1
        if self.iteration % self.config.target_sync == 0:
            sync_target(self.model, self.target)
        if data.grasped_target != -1:
            self.grasp_window.append(data.grasped_target)
        if data.grasp is not None:
            self._record_grasp(*data.grasp)
        if data.coord_hit is not None:
            self.coord_window.append(data.coord_hit)
        coord_loss = float("nan")
        if stage.train_coordinator and self.iteration % self.config.coordinator.update_every == 0:
            coord_loss = self._update_coordinators()
        seconds = data.seconds if data.seconds is not None else time.perf_counter() - self._iteration_started
        rec = IterationRecord(self.iteration, stage.name, self.episode, data.primitive, data.reward,
                              data.grasped_target, loss, round(data.epsilon if data.epsilon is not None
                                                               else self.epsilon(), 4),
                              data.p_c, coord_loss, round(seconds, 4))
        self._log.writerow(rec.row())
        self._iteration_started = time.perf_counter()
        if self.progress:
            self.progress(rec, self)

    def _priority(self, transition: dict, d) -> float | None:
        """An actor's initial priority for a transition (Ape-X): |y - Q(s, a)| under its copy of the models
        (None without a decision: the replay's maximum)."""
        from iosg_cli.train.dqn_update import future_value

        if d is None:
            return None
        grasp, r, i, j = (int(v) for v in transition["action"])
        q = float((d.q_grasp if grasp else d.q_push)[r, i, j])
        if transition["done"]:
            future = 0.0
        elif "future" in transition:
            future = float(transition["future"])
        else:
            future = future_value(self.target, transition["next_state"],
                                  self.model if self.update_cfg.double_dqn else None)
        return abs(transition["reward"] + self.config.gamma * future - q)

    def _add_oracle_tries(self, tries, executed: Action, obs, d, truth, data: StepData,
                          initial_priorities: bool = False) -> None:
        """The grasps the oracle simulated on this state, as labelled grasp transitions and coordinator samples.

        The simulator undid each try, so its next state is taken as the state itself (a failed grasp leaves
        the scene nearly as it was; a grasp that held the target ends the episode and needs none).
        """
        from iosg_cli.policy.coordinator import grasp_sample
        from iosg_cli.tasks.rewards import grasp_reward, visible_target

        mask = visible_target(truth)
        for action, held in tries:
            if action == executed:
                continue                         # the executed motion is recorded with its real outcome
            reward = grasp_reward(held, bool(mask[action.i, action.j]))
            transition = self._transition(obs, action, reward, obs, held)
            data.transitions.append((transition, self._priority(transition, d) if initial_priorities else None))
            if d is not None:
                data.oracle_grasps.append((*grasp_sample(d, action.r, action.i, action.j), int(held)))

    def _record_grasp(self, features: np.ndarray, crop: np.ndarray, label: int, iteration: int | None = None) -> None:
        """A coordinator sample (five features, m_t, target grasped): kept for f_a and written to RUN/coordinator."""
        self.coord_samples["features"].append(features.astype(np.float32))
        self.coord_samples["crops"].append(crop.astype(np.float16))
        self.coord_samples["labels"].append(label)
        self.recorder.add(features, crop, label, self.iteration if iteration is None else iteration)

    def _transition(self, obs, action: Action, reward: float, nxt, done: bool) -> dict:
        from iosg_cli.policy.coordinator import similarity_input
        from iosg_cli.train.replay import compact_state

        def state(o):
            return compact_state(o.heightmaps.color, o.heightmaps.depth, similarity_input(o))

        current = state(obs)
        tr = {"state": current, "next_state": current if nxt is obs else state(nxt),   # oracle tries: s' = s
              "action": np.array([int(action.primitive == Primitive.GRASP), action.r, action.i, action.j], np.int64),
              "reward": float(reward), "done": bool(done)}
        if self.update_cfg.stored_future:
            tr["future"] = 0.0 if done else self._future(nxt, tr["next_state"])
        return tr

    def _future(self, nxt, compact: dict) -> float:
        """The next state's value for ``stored_future``: one target-network pass per observation, the first time
        it is a next state (the oracle's tries on that state at the next step, whose next state is the state
        itself, reuse that value, as every stored value is kept from when it was computed)."""
        from iosg_cli.train.dqn_update import future_value

        cached = self._future_cache
        if cached is not None and cached[0] is nxt:
            return cached[1]
        value = future_value(self.target, compact, self.model if self.update_cfg.double_dqn else None)
        self._future_cache = (nxt, value)
        return value

    # ------------------------------------------------------------ the loop
    def run(self, max_iterations: int | None = None, executor=None, actors: int = 0, alpha: float = 1.0) -> dict:
        """Train until the schedule ends (or ``max_iterations`` more, at an episode end); checkpoint and return.

        ``actors`` > 0: experience comes from that many actors run by ``executor`` (``actor_learner``).
        """
        if self.saved_actors is not None and self.saved_actors != actors:
            was = f"--actors {self.saved_actors}" if self.saved_actors else "the serial loop (no --actors)"
            raise IosgError(f"this run was trained with {was}", source=str(self.run_dir), field="actors",
                            fix=f"resume with {was} (a resumed run repeats the uninterrupted one exactly)")
        self.actors = actors
        with self._open_log() as handle:
            if actors > 0:
                from iosg_cli.train.actor_learner import run_with_actors

                run_with_actors(self, executor, actors, alpha, max_iterations)
            else:
                self._run_serial(handle, max_iterations)
        if self.iteration != self.last_checkpoint:
            self.save_checkpoint()
        return self.summary()

    @contextmanager
    def _open_log(self):
        """RUN/log.csv opened for appending (its header written once) as ``self._log``; the recorder ready."""
        from iosg_cli.train.coordinator_data import CoordinatorRecorder

        self.run_dir.mkdir(parents=True, exist_ok=True)
        if self.recorder is None:
            self.recorder = CoordinatorRecorder(self.run_dir)
        log_path = self.run_dir / "log.csv"
        new_log = not log_path.exists()
        with open(log_path, "a", newline="") as handle:
            self._log_handle = handle
            self._log = csv.DictWriter(handle, fieldnames=LOG_FIELDS)
            if new_log:
                self._log.writeheader()
            yield handle

    def end_episode(self, moved: bool, empty: int, scene_source: str) -> int:
        """Count an episode; refuse a scene whose episodes keep ending before the first motion; move to the
        next stage when this one's iterations are done. Returns the run of empty episodes so far."""
        self.episode += 1
        empty = 0 if moved else empty + 1
        if empty >= MAX_EMPTY_EPISODES:
            raise IosgError(f"{empty} episodes in a row ended before the first motion (the scene does not "
                            f"load validly, or starts solved)", source=scene_source,
                            field=f"stages[{self.stage_index}].scene", fix="check the scene with "
                            "'iosg scenes render', or use another training scene")
        if self.iteration - self.stage_start >= self.stage.iterations:
            self.stage_index += 1
            self.stage_start = self.iteration
        return empty

    @property
    def checkpoint_due(self) -> bool:
        return self.iteration - self.last_checkpoint >= self.config.checkpoint_every or self.done

    def _run_serial(self, handle, max_iterations: int | None) -> None:
        """The serial loop: episodes in this process's simulator, a TD update after every motion."""
        from iosg_cli.perception.pipeline import make_perceiver
        from iosg_cli.rollout import rollout
        from iosg_cli.scene.loader import load_scene
        from iosg_cli.sim.env import TabletopEnv
        from iosg_cli.tasks import make_task

        perceive = make_perceiver(self.config.similarity, self.config.segmenter, self.config.similarity_model)
        stop_at = None if max_iterations is None else self.iteration + max_iterations
        scenes: dict[str, object] = {}
        empty = 0
        with TabletopEnv() as env:
            self._push_length = env.config.primitives.push_length
            self._policy = TrainingPolicy(self)
            while not self.done and (stop_at is None or self.iteration < stop_at):
                stage = self.stage
                if stage.scene not in scenes:
                    scenes[stage.scene] = load_scene(training_scene_file(stage.scene))
                scene = scenes[stage.scene]
                scene.max_motions = self.config.episode_motions
                seed = int(self.rng.integers(2 ** 31))
                self._iteration_started = time.perf_counter()
                if stage.train_coordinator or stage.kind == "coordinator":
                    self._ensure_coordinators()
                before = self.iteration
                rollout(env, scene, self._policy, make_task(scene), seed=seed, perceive=perceive, truth=env,
                        num_rotations=self.model.config.num_rotations, scene_name=scene.name, on_step=self.on_step)
                empty = self.end_episode(self.iteration > before, empty, str(training_scene_file(stage.scene)))
                handle.flush()
                if self.checkpoint_due:
                    self.save_checkpoint()

    # ------------------------------------------------------------ checkpoints
    def save_checkpoint(self) -> Path:
        from iosg_cli.models.coordinator import save_coordinator
        from iosg_cli.models.dqn import save_dqn
        from iosg_cli.train.checkpoints import optimizer_tensors, save_run_checkpoint
        from safetensors.torch import save_file

        self.recorder.flush()

        def save(folder: Path) -> None:
            save_dqn(self.model, folder / "dqn")
            save_file({k: v.contiguous() for k, v in self.target.state_dict().items()}, str(folder / "target_dqn.safetensors"))
            for variant, model in self.coordinators.items():
                save_coordinator(model, folder / BUNDLE_FOLDERS[variant])
                tensors, scalars = optimizer_tensors(self.coord_optimizers[variant])
                save_file(tensors or {"empty": torch.zeros(1)}, str(folder / f"optimizer_{variant}.safetensors"))
                atomic_write_json(folder / f"optimizer_{variant}.json", scalars)
            self.replay.save(folder / "replay.npz")
            atomic_write_json(folder / "train_config.json", self.config.to_dict())

        state = {"iteration": self.iteration, "episode": self.episode, "stage_index": self.stage_index,
                 "stage_start": self.stage_start, "seed": self.seed, "rng": _rng_state(self.rng),
                 "grasp_window": list(self.grasp_window), "coord_window": list(self.coord_window),
                 "coordinators": sorted(self.coordinators), "normalised": self.normalised, "updates": self.updates,
                 "actors": self.actors,
                 "wall_seconds": self.wall_seconds()}
        folder = save_run_checkpoint(self.run_dir, self.iteration, save, self.optimizer, state,
                                     keep=self.config.keep_checkpoints)
        self.last_checkpoint = self.iteration
        self.write_curves()
        return folder

    def restore(self, folder: Path) -> None:
        """Continue from a checkpoint folder exactly (models, optimisers, replay, RNGs, schedule)."""
        from iosg_cli.models.checkpoint import load_checkpoint
        from iosg_cli.models.dqn import DQNModel
        from iosg_cli.train.checkpoints import damaged, restore_optimizer
        from iosg_cli.train.coordinator_data import CoordinatorRecorder, load_samples
        from iosg_cli.train.replay import PrioritizedReplay

        try:
            self.model.load_state_dict(load_checkpoint(folder / "dqn", "iosg-dqn", DQNModel).state_dict())
        except RuntimeError as exc:
            raise damaged(folder / "dqn" / "config.json", f"not the DQN of this run's training config "
                                                         f"({str(exc).splitlines()[0]})") from None
        _load_safetensors(self.target, folder / "target_dqn.safetensors")
        state = restore_optimizer(folder, self.optimizer)
        torch_rng = torch.get_rng_state()         # restore_optimizer set it from optimizer.safetensors
        for variant in _state_list(state, "coordinators", folder):
            self._restore_coordinator(folder, variant)
        self.replay = PrioritizedReplay.load(folder / "replay.npz")
        self._restore_state(state, folder / "trainer_state.json")
        self.recorder = CoordinatorRecorder(self.run_dir, resume_iteration=self.iteration)
        try:
            samples = load_samples(self.run_dir, up_to_iteration=self.iteration)
            self.coord_samples = {"features": list(samples["features"]), "crops": list(samples["crops"]),
                                  "labels": [int(v) for v in samples["labels"]]}
        except IosgError:
            self.coord_samples = {"features": [], "crops": [], "labels": []}
        _truncate_log(self.run_dir / "log.csv", self.iteration)
        torch.set_rng_state(torch_rng)            # last: building the models above drew from it

    def _restore_coordinator(self, folder: Path, variant: str) -> None:
        """One coordinator of a checkpoint and its optimiser."""
        from iosg_cli.models.checkpoint import load_checkpoint
        from iosg_cli.models.coordinator import CoordinatorModel
        from iosg_cli.train.checkpoints import damaged, read_state, read_tensors, restore_optimizer_state

        if variant not in BUNDLE_FOLDERS:
            raise damaged(folder / "trainer_state.json", f"damaged: it lists an unknown coordinator {variant!r}")
        model = load_checkpoint(folder / BUNDLE_FOLDERS[variant], "iosg-coordinator", CoordinatorModel).to(self.device)
        self.coordinators[variant] = model
        opt = torch.optim.Adam(model.parameters(), lr=self.config.coordinator.lr)
        tensors = folder / f"optimizer_{variant}.safetensors"
        scalars = folder / f"optimizer_{variant}.json"
        restore_optimizer_state(opt, read_tensors(tensors), read_state(scalars), tensors, scalars)
        self.coord_optimizers[variant] = opt

    def _restore_state(self, state: dict, source: Path) -> None:
        """The schedule, windows, counters and numpy RNG from trainer_state.json."""
        from iosg_cli.train.checkpoints import damaged

        try:
            self.iteration, self.episode = int(state["iteration"]), int(state["episode"])
            self.stage_index, self.stage_start = int(state["stage_index"]), int(state["stage_start"])
            _set_rng_state(self.rng, state["rng"])
            self.grasp_window = deque(state["grasp_window"], maxlen=WINDOW)
            self.coord_window = deque(state["coord_window"], maxlen=WINDOW)
            self.normalised = bool(state.get("normalised", False))
            self.updates = int(state.get("updates", 0))
            self.saved_actors = int(state.get("actors", 0))
            self.wall_before, self._wall_start = float(state.get("wall_seconds", 0.0)), time.perf_counter()
        except KeyError as exc:
            raise damaged(source, f"incomplete: it lacks {exc}") from None
        except (TypeError, ValueError) as exc:
            raise damaged(source, f"damaged ({type(exc).__name__}: {exc})") from None
        self.last_checkpoint = self.iteration

    # ------------------------------------------------------------ reports
    def wall_seconds(self) -> float:
        """Wall time of the run so far, all sessions together (up to the last checkpoint of killed ones)."""
        return self.wall_before + time.perf_counter() - self._wall_start

    def summary(self) -> dict:
        rows = read_log(self.run_dir / "log.csv")
        grasps = [r for r in rows if r["primitive"] == "grasp"]
        last = grasps[-WINDOW:]
        return {"iterations": self.iteration, "episodes": self.episode,
                "stage": self.config.stages[min(self.stage_index, len(self.config.stages) - 1)].name,
                "finished": self.done, "grasps": len(grasps),
                "target_grasp_rate_last_200": (float(np.mean([float(r["grasp_target"]) for r in last]))
                                               if last else None),
                "coordinator_accuracy_last_200": (float(np.mean(self.coord_window)) if self.coord_window else None),
                "median_iteration_seconds": (float(np.median([float(r["seconds"]) for r in rows])) if rows else None),
                "actors": self.actors, "learner_updates": self.updates,
                "learner_seconds": round(self.learner_seconds, 3),   # actors: this session's learning time
                "wall_hours": round(self.wall_seconds() / 3600.0, 3)}

    def write_curves(self) -> Path:
        from iosg_cli.train.plots import dqn_curves

        return dqn_curves(read_log(self.run_dir / "log.csv"), self.run_dir / "curves.png", WINDOW)


def _load_safetensors(model: torch.nn.Module, path: Path) -> None:
    """A checkpoint's safetensors weights into ``model``; missing, damaged or unfitting ones are a clear error."""
    from iosg_cli.train.checkpoints import damaged, read_tensors

    try:
        model.load_state_dict(read_tensors(path))
    except RuntimeError as exc:
        raise damaged(path, f"not weights of this model ({str(exc).splitlines()[0]})") from None


def _state_list(state: dict, key: str, folder: Path) -> list:
    from iosg_cli.train.checkpoints import damaged

    value = state.get(key, [])
    if not isinstance(value, list):
        raise damaged(folder / "trainer_state.json", f"damaged: {key} is not a list")
    return value


def set_normalisation(model, mean: np.ndarray, std: np.ndarray) -> None:
    """Feature normalisation of a coordinator (kept in its config.json)."""
    model.config.feature_mean = [float(v) for v in mean]
    model.config.feature_std = [float(v) for v in std]
    model.feature_mean.copy_(torch.as_tensor(model.config.feature_mean))
    model.feature_std.copy_(torch.as_tensor(model.config.feature_std))


def read_log(path: Path) -> list[dict]:
    if not Path(path).is_file():
        return []
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def _truncate_log(path: Path, iteration: int) -> None:
    """Drop log rows past ``iteration`` (written by an interrupted run after its last checkpoint)."""
    rows = read_log(path)
    kept = [r for r in rows if int(r["iteration"]) <= iteration]
    if len(kept) == len(rows):
        return
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=LOG_FIELDS)
    writer.writeheader()
    writer.writerows(kept)
    atomic_write_text(path, buf.getvalue())


RUN_MARKER = "iosg-run.json"


def _run_settings(run: Path, config: DQNTrainConfig | None, seed: int | None, config_given: bool):
    """(config, seed, new) of a run folder, checked; writes nothing.

    A folder that exists, is not empty and was not made by ``iosg train-dqn`` is refused;
    so is a resumed run given a different config or seed.
    """
    from iosg_cli.run_lock import refuse_foreign_folder
    from iosg_cli.train.dqn_config import check_config, config_from_dict, load_config

    marker = run / RUN_MARKER
    refuse_foreign_folder(run, marker.is_file(), "--run", "the run folder is a file",
                          "the run folder exists and was not made by 'iosg train-dqn'",
                          "give a new or empty folder for --run (nothing in it is changed)", list_held=False)
    if marker.is_file():
        try:
            recorded = json.loads(marker.read_text())
            saved = config_from_dict(recorded["config"], str(marker))
            saved_seed = int(recorded["seed"])
        except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
            raise IosgError(f"the run's {RUN_MARKER} is damaged ({exc})", source=str(marker),
                            fix="restore it, or train into a new --run folder") from None
        if config_given and config is not None and config.to_dict() != saved.to_dict():
            raise IosgError("this run was started with another training config", source=str(marker), field="config",
                            fix="resume without --config, or train into a new --run folder")
        if seed is not None and seed != saved_seed:
            raise IosgError(f"this run was started with --seed {saved_seed}", source=str(marker), field="seed",
                            fix=f"resume with --seed {saved_seed}, or train into a new --run folder")
        return saved, saved_seed, False
    config = config or load_config()
    check_config(config)                     # everything it names exists, before the folder is claimed
    return config, 0 if seed is None else seed, True


def prepare_run(run_dir: str | Path, config: DQNTrainConfig | None, seed: int | None, config_given: bool):
    """The config and seed of a run folder: a new run records them; a resumed run keeps its own.

    Refusals as in ``_run_settings``; call it holding the folder's lock (``claimed_run`` does both).
    """
    run = Path(run_dir)
    config, seed, new = _run_settings(run, config, seed, config_given)
    if new:
        run.mkdir(parents=True, exist_ok=True)
        atomic_write_json(run / RUN_MARKER, {"kind": "train-dqn", "seed": seed, "config": config.to_dict()})
    return config, seed


@contextmanager
def claimed_run(run_dir: str | Path, config: DQNTrainConfig | None, seed: int | None, config_given: bool):
    """The run folder locked by this process for the block, and prepared: yields (config, seed).

    Refusals (a foreign folder, changed options) come before anything is written; a folder another
    process trains in is refused naming it (``run_lock``).
    """
    from iosg_cli.run_lock import folder_lock

    _run_settings(Path(run_dir), config, seed, config_given)
    with folder_lock(run_dir, "train-dqn"):
        yield prepare_run(run_dir, config, seed, config_given)


def train_dqn(run_dir: str | Path, config: DQNTrainConfig, seed: int = 0, device: str = "cpu", resume: bool = True,
              max_iterations: int | None = None, progress=None, actors: int = 0, executor=None,
              alpha: float = 1.0) -> dict:
    """Train (or resume) a run; returns the summary (also written to summary.json).

    ``actors`` > 0: Ape-X-style actors (``actor_learner``) on ``executor`` (an ``ExecutorConfig``; default:
    ``actors`` local processes). The run folder is locked for the run (``run_lock``)."""
    from iosg_cli.run_lock import folder_lock

    with folder_lock(run_dir, "train-dqn"):
        return _train(run_dir, config, seed, device, resume, max_iterations, progress, actors, executor, alpha)


def _train(run_dir, config, seed, device, resume, max_iterations, progress, actors, executor, alpha) -> dict:
    from iosg_cli.train.checkpoints import last_checkpoint
    from iosg_cli.train.coordinator_data import CoordinatorRecorder

    trainer = DQNTrainer(run_dir, config, seed, device, progress)
    folder = last_checkpoint(Path(run_dir)) if resume else None
    if folder is not None:
        trainer.restore(folder)
    else:                        # a new run, or one stopped before its first checkpoint: start over cleanly
        trainer.recorder = CoordinatorRecorder(run_dir, resume_iteration=0 if (Path(run_dir) / "coordinator").is_dir()
                                               else None)
        _truncate_log(Path(run_dir) / "log.csv", 0)
    if actors > 0:
        from iosg_cli.parallel.executor import ExecutorConfig, make_executor

        with make_executor(executor or ExecutorConfig(workers=actors)) as pool:
            summary = trainer.run(max_iterations, pool, actors, alpha)
    else:
        summary = trainer.run(max_iterations)
    atomic_write_json(Path(run_dir) / "summary.json", summary)
    return summary
