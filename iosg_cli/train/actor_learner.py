"""Distributed experience collection for ``iosg train-dqn --actors N`` (Ape-X style, in rounds).

Each round, the learner sends its current weights (DQN, target network, f_a once it has started
learning) to N actors; actor ``a`` plays one training episode with its own epsilon
(``epsilon ** (1 + alpha * a / (N - 1))``: Ape-X's spread, from the schedule's epsilon for actor 0
to greedier ones) and
sends the transitions with their initial priorities (|y - Q(s, a)| under its copy of the models) to
the replay (on Ray: a replay actor of its own, ``replay_actor``; locally: back to the learner), and
returns the coordinator samples and the log fields. The learner then adds every transition to the
prioritised replay in actor order and does the stage's TD updates per motion, as the serial loop
does, and the next round broadcasts the new weights (every ``N x motions`` learner steps).

An actor's episode depends only on the run seed, the episode index, its actor index and the
weights it was sent, so a run gives the same result on local processes or Ray, and a killed actor
(its worker process dies) is simply run again by the executor. Checkpoints are taken at round
ends and hold everything the learner has (models, optimisers, replay with priorities, RNGs, stage):
a resumed run repeats exactly what an uninterrupted one does.
"""

from __future__ import annotations

import io
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import torch



@dataclass(frozen=True)
class ActorJob:
    config: dict            # DQNTrainConfig.to_dict()
    run_seed: int
    stage_index: int
    stage_start: int
    iteration: int          # the learner's iteration when the round began (the epsilon schedule)
    episode: int            # the global index of the episode this actor plays (its seeds)
    actor: int
    actors: int
    alpha: float
    scene_file: str         # the stage's training scene (absolute, on the driver)
    weights: bytes
    replay: object = None   # Ray: the replay actor the transitions go to (None: back to the learner)


@dataclass
class Episode:
    steps: list             # StepData of every motion
    seconds: float


def actor_exponent(actor: int, actors: int, alpha: float) -> float:
    """Ape-X's per-actor epsilon exponent: 1 for the first actor, 1 + alpha for the last."""
    return 1.0 if actors <= 1 else 1.0 + alpha * actor / (actors - 1)


def weights_snapshot(trainer) -> bytes:
    """The models an actor needs to act as the learner would now."""
    state = {"dqn": trainer.learner.model.state_dict(), "target": trainer.learner.target.state_dict()}
    coord = trainer.coord.acting
    if coord is not None:
        state["coordinator"] = coord.state_dict()
    buf = io.BytesIO()
    torch.save(state, buf)
    return buf.getvalue()


def _actor_models(config, data: bytes):
    """CollectorModels with the weights the learner sent."""
    from iosg_cli.models.coordinator import CoordinatorModel
    from iosg_cli.models.dqn import DQNModel
    from iosg_cli.train.collector import CollectorModels

    state = torch.load(io.BytesIO(data), weights_only=True)
    dqn, target = DQNModel(**config.dqn), DQNModel(**config.dqn)
    dqn.load_state_dict(state["dqn"])
    target.load_state_dict(state["target"])
    dqn.eval()
    target.eval()
    coordinator = None
    if "coordinator" in state:
        coordinator = CoordinatorModel(variant="iosg", tau=config.coordinator.tau)
        coordinator.load_state_dict(state["coordinator"])
        coordinator.config.feature_mean = [float(v) for v in coordinator.feature_mean]
        coordinator.config.feature_std = [float(v) for v in coordinator.feature_std]
        coordinator.eval()
    return CollectorModels(dqn, target, coordinator)


def play_episode(job: ActorJob, view) -> Episode:
    """One actor's training episode with the weights it was sent (runs wherever the executor puts it)."""
    from iosg_cli.perception.pipeline import make_perceiver
    from iosg_cli.sim.env import TabletopEnv
    from iosg_cli.train.collector import Collector, run_episode
    from iosg_cli.train.dqn_config import config_from_dict
    from iosg_cli.train.schedule import Schedule

    started = time.perf_counter()
    torch.set_num_threads(1)
    config = config_from_dict(job.config, "the learner's training config")
    config = replace(config, similarity_model=view.path(config.similarity_model))
    schedule = Schedule(config.stages, job.stage_index, job.stage_start, job.iteration,
                        actor_exponent(job.actor, job.actors, job.alpha))
    rng = np.random.default_rng(np.random.SeedSequence([job.run_seed, 0xAC7, job.episode]))
    collector = Collector(config, schedule, _actor_models(config, job.weights), rng)
    perceive = make_perceiver(config.similarity, config.segmenter, config.similarity_model)
    steps = []
    clock = [time.perf_counter()]

    def collect(tr) -> None:
        data = collector.collect(tr, initial_priorities=True)
        data.seconds = time.perf_counter() - clock[0]
        data.epsilon = schedule.epsilon()
        steps.append(data)
        clock[0] = time.perf_counter()

    with TabletopEnv() as env:
        collector.bind(env)
        run_episode(env, collector, {}, Path(view.path(job.scene_file)), config.episode_motions,
                    int(rng.integers(2 ** 31)), perceive, collect)
    if job.replay is not None:              # straight to the replay actor; the learner commits them in order
        import ray

        ray.get([job.replay.stage.remote((job.episode, k), data.transitions) for k, data in enumerate(steps)])
        for k, data in enumerate(steps):
            data.transitions, data.staged = [], (job.episode, k)
    return Episode(steps, time.perf_counter() - started)


def _files(trainer) -> list[Path]:
    """What remote actors read: every stage's training scene and the files it names, the similarity model."""
    from iosg_cli.evaluation.inputs import scene_inputs
    from iosg_cli.train.dqn_config import stage_scenes, training_scene_file

    files: list[Path] = []
    for stage in trainer.config.stages:
        files += [f for name in stage_scenes(stage) for f in scene_inputs(training_scene_file(name))]
    model = trainer.config.similarity_model                  # already absolute (driver_path)
    return files + ([Path(model)] if model and Path(model).exists() else [])


def run_with_actors(trainer, executor, actors: int, alpha: float = 1.0, max_iterations: int | None = None) -> None:
    """The learner's loop: rounds of N actor episodes until the schedule ends (or ``max_iterations`` more,
    at a round end); a checkpoint at the first round end after ``checkpoint_every`` iterations. On Ray
    the replay runs as an actor of its own (``replay_actor``) that the actors send their transitions to."""
    from iosg_cli.parallel.shipping import driver_path

    trainer.config = replace(trainer.config, similarity_model=driver_path(trainer.config.similarity_model))
    files = _files(trainer) if executor.backend == "ray" else []
    remote = None
    if executor.backend == "ray":                # the replay as an actor of its own, on the cluster
        from iosg_cli.train.replay_actor import RemoteReplay

        remote = trainer.learner.replay = RemoteReplay(trainer.learner.replay)
    try:
        _rounds(trainer, executor, actors, alpha, max_iterations, files, remote)
        if remote is not None:                   # back into this process, as it is now (the last checkpoint)
            trainer.learner.replay = remote.local()
    finally:
        if remote is not None:
            remote.close()


def _rounds(trainer, executor, actors: int, alpha: float, max_iterations: int | None, files, remote) -> None:
    from iosg_cli.train.dqn_config import episode_scene

    stop_at = None if max_iterations is None else trainer.iteration + max_iterations
    empty = 0
    while not trainer.done and (stop_at is None or trainer.iteration < stop_at):
        stage = trainer.stage
        trainer.prepare_stage()
        weights = weights_snapshot(trainer)
        if remote is not None:
            remote.drop_staged()                 # what a cut-short round staged and the learner never took
        sch = trainer.schedule
        jobs = [ActorJob(trainer.config.to_dict(), trainer.seed, sch.stage_index, sch.stage_start, sch.iteration,
                         trainer.episode + a, a, actors, alpha,
                         str(episode_scene(stage, trainer.episode + a).resolve()), weights,
                         None if remote is None else remote.handle)
                for a in range(actors)]
        episodes = executor.map(play_episode, jobs, files)
        learn_started = time.perf_counter()
        for episode in episodes:
            if trainer.done:
                break
            trainer.prepare_stage()
            for data in episode.steps:
                trainer.learn_step(data)
            empty = trainer.end_episode(bool(episode.steps), empty, str(episode_scene(trainer.stage, trainer.episode)))
        trainer.learner_seconds += time.perf_counter() - learn_started
        trainer.log_handle.flush()
        if trainer.checkpoint_due:
            trainer.save_checkpoint()
