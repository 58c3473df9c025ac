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
import json
import time
from collections import deque
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from iosg_cli.errors import IosgError
from iosg_cli.fileio import atomic_write_json
from iosg_cli.train.collector import StepData, run_episode
from iosg_cli.train.dqn_config import DQNTrainConfig, StageConfig, episode_scene
from iosg_cli.train import validation
from iosg_cli.train.schedule import Schedule

LOG_FIELDS = ("iteration", "stage", "episode", "primitive", "reward", "grasp_target", "changed", "tries", "loss",
              "label_loss", "margin_loss", "epsilon", "p_c", "coordinator_loss", "seconds", "scan_loss")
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
    changed: int               # 1 when the motion changed the scene (VPG's test) or held something
    tries: int                 # motions tried and undone on this state (dense labels)
    loss: float                # TD loss
    label_loss: float
    margin_loss: float
    epsilon: float
    p_c: float
    coordinator_loss: float
    seconds: float
    scan_loss: float = float("nan")   # last: a log written before scans gains the column on resume

    def row(self) -> dict:
        return {k: getattr(self, k) for k in LOG_FIELDS}


def _rng_state(rng: np.random.Generator) -> dict:
    return rng.bit_generator.state


def _set_rng_state(rng: np.random.Generator, state: dict) -> None:
    rng.bit_generator.state = state


class DQNTrainer:
    """The training run: a collector, a learner and the coordinator fitting, on one stage schedule,
    with the run's log, RNG and checkpoints; resumable exactly."""

    def __init__(self, run_dir: str | Path, config: DQNTrainConfig, seed: int = 0, device: str = "cpu",
                 progress: Callable[[IterationRecord, "DQNTrainer"], None] | None = None):
        from iosg_cli.train.collector import Collector, CollectorModels
        from iosg_cli.train.coordinator_fit import CoordinatorFit
        from iosg_cli.train.learner import Learner

        self.run_dir = Path(run_dir)
        self.config = config
        self.seed = seed
        self.device = device
        self.progress = progress
        torch.manual_seed(seed)
        self.rng = np.random.default_rng(seed)
        self.schedule = Schedule(config.stages)
        self.learner = Learner(config, device)
        self.coord = CoordinatorFit(config.coordinator, device)
        self.collector = Collector(config, self.schedule, CollectorModels(self.learner.model, self.learner.target),
                                   self.rng, device)
        self.episode = 0
        self.actors = 0                             # 0: the serial loop; N: N actors and this learner
        self.saved_actors = None                    # the checkpoint's, once restored
        self.learner_seconds = 0.0                  # time the learner spent learning (actors' rounds apart)
        self.last_checkpoint = 0
        self.checkpoints = 0                        # checkpoints taken (validation runs at every N-th)
        self.scalars = None                         # TensorBoard events (ScalarLog), open while the run trains
        self.grasp_window: deque = deque(maxlen=WINDOW)
        self.coord_window: deque = deque(maxlen=WINDOW)
        self.recorder = None
        self.log_handle = None
        self._iteration_started = time.perf_counter()
        self.wall_before = 0.0                      # wall seconds of earlier sessions of this run
        self._wall_start = time.perf_counter()

    # ------------------------------------------------------------ schedule
    @property
    def iteration(self) -> int:
        return self.schedule.iteration

    @property
    def stage(self) -> StageConfig:
        return self.schedule.stage

    @property
    def done(self) -> bool:
        return self.schedule.done

    @property
    def model(self):
        return self.learner.model

    def prepare_stage(self) -> None:
        """Coordinators built when the stage uses them; the collector acting with f_a once it learns."""
        stage = self.stage
        if stage.train_coordinator or stage.kind == "coordinator":
            self.coord.ensure()
        self.collector.models.coordinator = self.coord.acting

    # ------------------------------------------------------------ one motion
    def on_step(self, tr) -> None:
        """One motion of the serial loop: what it taught (the collector), then learning from it."""
        self.learn_step(self.collector.collect(tr))

    def learn_step(self, data: StepData) -> None:
        """The learner's half of one motion: replay and labels, updates, target sync, coordinators, log."""
        stage = self.stage
        next_iteration = self.iteration + 1
        self.learner.take(data)
        for features, crop, label in data.tried_grasps:
            # recorded under the iteration this motion completes, like the executed grasp
            self._record_grasp(features, crop, label, next_iteration)
        losses = self.learner.learn(stage, self.rng, next_iteration)
        self.schedule.iteration = next_iteration
        if self.iteration % self.config.target_sync == 0:
            self.learner.sync()
        if data.grasped_target != -1:
            self.grasp_window.append(data.grasped_target)
        if data.grasp is not None:
            self._record_grasp(*data.grasp)
        if data.coord_hit is not None:
            self.coord_window.append(data.coord_hit)
        coord_loss = float("nan")
        if stage.train_coordinator and self.iteration % self.config.coordinator.update_every == 0:
            coord_loss = self.coord.update(self.rng)
            self.collector.models.coordinator = self.coord.acting
        seconds = data.seconds if data.seconds is not None else time.perf_counter() - self._iteration_started
        rec = IterationRecord(self.iteration, stage.name, self.episode, data.primitive, data.reward,
                              data.grasped_target, int(data.changed), data.tries, losses["loss"],
                              losses["label_loss"], losses["margin_loss"],
                              round(data.epsilon if data.epsilon is not None else self.schedule.epsilon(), 4),
                              data.p_c, coord_loss, round(seconds, 4), losses["scan_loss"])
        self._log.writerow(rec.row())
        self.scalars.add(self.iteration, rec.row())
        self._iteration_started = time.perf_counter()
        if self.progress:
            self.progress(rec, self)

    def _record_grasp(self, features: np.ndarray, crop: np.ndarray, label: int, iteration: int | None = None) -> None:
        """A coordinator sample (five features, m_t, target grasped): kept for f_a and written to RUN/coordinator."""
        self.coord.add(features, crop, label)
        self.recorder.add(features, crop, label, self.iteration if iteration is None else iteration)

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
        with self._open_log():
            if actors > 0:
                from iosg_cli.train.actor_learner import run_with_actors

                run_with_actors(self, executor, actors, alpha, max_iterations)
            else:
                self._run_serial(max_iterations)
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
        if not new_log:
            from iosg_cli.train.checkpoints import upgrade_header

            upgrade_header(log_path, LOG_FIELDS)
        from iosg_cli.train.scalars import ScalarLog

        with open(log_path, "a", newline="") as handle, \
                ScalarLog(self.run_dir, self.config.tensorboard, purge_step=self.iteration + 1) as scalars:
            self.log_handle, self.scalars = handle, scalars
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
                            field=f"stages[{self.schedule.stage_index}].scene", fix="check the scene with "
                            "'iosg scenes render', or use another training scene")
        self.schedule.advance_at_episode_end()
        return empty

    @property
    def checkpoint_due(self) -> bool:
        return self.iteration - self.last_checkpoint >= self.config.checkpoint_every or self.done

    def _run_serial(self, max_iterations: int | None) -> None:
        """The serial loop: episodes in this process's simulator, the learner's updates after every motion."""
        from iosg_cli.perception.pipeline import make_perceiver
        from iosg_cli.sim.env import TabletopEnv

        perceive = make_perceiver(self.config.similarity, self.config.segmenter, self.config.similarity_model)
        stop_at = None if max_iterations is None else self.iteration + max_iterations
        scenes: dict[str, object] = {}
        empty = 0
        with TabletopEnv() as env:
            self.collector.bind(env)
            while not self.done and (stop_at is None or self.iteration < stop_at):
                self.prepare_stage()
                scene_file = episode_scene(self.stage, self.episode)
                before = self.iteration
                self._iteration_started = time.perf_counter()
                run_episode(env, self.collector, scenes, scene_file, self.config.episode_motions,
                            int(self.rng.integers(2 ** 31)), perceive, self.on_step)
                empty = self.end_episode(self.iteration > before, empty, str(scene_file))
                self.log_handle.flush()
                if self.checkpoint_due:
                    self.save_checkpoint()

    # ------------------------------------------------------------ checkpoints
    def save_checkpoint(self) -> Path:
        from iosg_cli.train.checkpoints import save_run_checkpoint

        self.recorder.flush()

        def save(folder: Path) -> None:
            self.learner.save(folder)
            self.coord.save(folder)
            atomic_write_json(folder / "train_config.json", self.config.to_dict())

        sch = self.schedule
        state = {"iteration": sch.iteration, "episode": self.episode, "stage_index": sch.stage_index,
                 "stage_start": sch.stage_start, "seed": self.seed, "rng": _rng_state(self.rng),
                 "grasp_window": list(self.grasp_window), "coord_window": list(self.coord_window),
                 "coordinators": sorted(self.coord.models), "normalised": self.coord.normalised,
                 "updates": self.learner.updates, "actors": self.actors, "wall_seconds": self.wall_seconds()}
        self.checkpoints += 1
        validated = None
        if validation.due(self.config, self.checkpoints):
            validated = validation.validate(self.learner.model, self.config, self.iteration)
        state["checkpoints"] = self.checkpoints
        folder = save_run_checkpoint(self.run_dir, self.iteration, save, self.learner.optimizer, state,
                                     keep=self.config.keep_checkpoints)
        if validated is not None:
            validation.append_row(self.run_dir, validated)
            self.scalars.add(self.iteration, validated, prefix="validation")
        self.scalars.flush()
        self.last_checkpoint = self.iteration
        self.write_curves()
        return folder

    def restore(self, folder: Path) -> None:
        """Continue from a checkpoint folder exactly (models, optimisers, replay, labels, RNGs, schedule)."""
        from iosg_cli.train.checkpoints import restore_optimizer
        from iosg_cli.train.coordinator_data import CoordinatorRecorder, load_samples

        self.learner.restore(folder)
        state = restore_optimizer(folder, self.learner.optimizer)
        torch_rng = torch.get_rng_state()         # restore_optimizer set it from optimizer.safetensors
        self.coord.restore(folder, _state_list(state, "coordinators", folder), bool(state.get("normalised", False)))
        self._restore_state(state, folder / "trainer_state.json")
        self.recorder = CoordinatorRecorder(self.run_dir, resume_iteration=self.iteration)
        try:
            samples = load_samples(self.run_dir, up_to_iteration=self.iteration)
            self.coord.samples = {"features": list(samples["features"]), "crops": list(samples["crops"]),
                                  "labels": [int(v) for v in samples["labels"]]}
        except IosgError:
            self.coord.samples = {"features": [], "crops": [], "labels": []}
        self.collector.models.coordinator = self.coord.acting
        _truncate_log(self.run_dir / "log.csv", self.iteration)
        validation.truncate(self.run_dir, self.iteration)
        torch.set_rng_state(torch_rng)            # last: building the models above drew from it

    def _restore_state(self, state: dict, source: Path) -> None:
        """The schedule, windows, counters and numpy RNG from trainer_state.json."""
        from iosg_cli.train.checkpoints import damaged

        sch = self.schedule
        try:
            sch.iteration, self.episode = int(state["iteration"]), int(state["episode"])
            sch.stage_index, sch.stage_start = int(state["stage_index"]), int(state["stage_start"])
            _set_rng_state(self.rng, state["rng"])
            self.grasp_window = deque(state["grasp_window"], maxlen=WINDOW)
            self.coord_window = deque(state["coord_window"], maxlen=WINDOW)
            self.learner.updates = int(state.get("updates", 0))
            self.checkpoints = int(state.get("checkpoints", 0))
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
        tries = sum(int(r.get("tries") or 0) for r in rows)
        wall = self.wall_seconds()
        return {"iterations": self.iteration, "episodes": self.episode,
                "stage": self.config.stages[min(self.schedule.stage_index, len(self.config.stages) - 1)].name,
                "finished": self.done, "grasps": len(grasps),
                "target_grasp_rate_last_200": (float(np.mean([float(r["grasp_target"]) for r in last]))
                                               if last else None),
                "coordinator_accuracy_last_200": (float(np.mean(self.coord_window)) if self.coord_window else None),
                "median_iteration_seconds": (float(np.median([float(r["seconds"]) for r in rows])) if rows else None),
                "labelled_tries": tries, "label_store": self.learner.labels.counts(),
                "labelled_tries_per_second": round(tries / wall, 3) if wall > 0 else None,
                "actors": self.actors, "learner_updates": self.learner.updates,
                "learner_seconds": round(self.learner_seconds, 3),   # actors: this session's learning time
                "wall_hours": round(wall / 3600.0, 3)}

    def write_curves(self) -> Path:
        from iosg_cli.train.plots import dqn_curves

        return dqn_curves(read_log(self.run_dir / "log.csv"), self.run_dir / "curves.png", WINDOW,
                          validation=validation.curve_rows(self.run_dir) or None)


def _state_list(state: dict, key: str, folder: Path) -> list:
    from iosg_cli.train.checkpoints import damaged

    value = state.get(key, [])
    if not isinstance(value, list):
        raise damaged(folder / "trainer_state.json", f"damaged: {key} is not a list")
    return value


def read_log(path: Path) -> list[dict]:
    from iosg_cli.train.checkpoints import read_rows

    return read_rows(path)


def _truncate_log(path: Path, iteration: int) -> None:
    """Drop log rows past ``iteration`` (written by an interrupted run after its last checkpoint)."""
    from iosg_cli.train.checkpoints import truncate_rows

    truncate_rows(path, LOG_FIELDS, iteration)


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
