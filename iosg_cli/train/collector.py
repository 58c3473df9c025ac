"""Experience collection for ``iosg train-dqn``: the training policy acts, each motion is labelled.

Used alike by the serial loop and by every actor (``actor_learner``). Per motion:

* the training policy decides (DQN Q-maps; epsilon-greedy by stage; f_a in stage 3; the heuristic
  oracle in an ``oracle`` stage) and, before the motion, tries motions in the simulator and undoes
  them (``tasks.tries``): the model's best distinct grasps, random grasps where S sees the target and
  on other objects, its best pushes, and in DAgger stages the oracle's grasp candidates;
* the executed motion becomes a TD transition whose future value counts only when the motion changed
  the scene (VPG's change test, ``change_pixels``) or held something, and the episode goes on;
* each try becomes a labelled item (its target is its reward), the oracle's executed motion a
  demonstration, and every grasp tried or executed a coordinator sample (features, m_t, label).

The collector reads the models and changes nothing but its own caches: learning is the learner's.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from iosg_cli.train.dqn_config import DQNTrainConfig
from iosg_cli.train.schedule import Schedule
from iosg_cli.types import Action, Primitive

COORDINATOR_SOURCES = ("best", "oracle")   # tries whose grasps teach f_a (its decision's own distribution)


@dataclass
class StepData:
    """What one motion gives the learner (made where the motion ran: here, or in an actor)."""

    primitive: str
    reward: float
    p_c: float
    transitions: list = field(default_factory=list)     # (transition, initial priority or None: the max)
    tried_grasps: list = field(default_factory=list)    # (features, m_t, label) of grasps tried and undone
    labelled: tuple | None = None                       # (compact state, [(action, reward, held, source), ...])
    demo: np.ndarray | None = None                      # the oracle's executed action (a demonstration)
    grasped_target: int = -1                            # 1 / 0 for a grasp, -1 for a push
    grasp: tuple | None = None                          # (features, m_t, label) of the executed grasp
    coord_hit: int | None = None                        # whether f_a's call (p_c >= tau) was right
    changed: bool = True                                # the motion changed the scene (VPG's test) or held something
    seconds: float | None = None                        # an actor's time for the motion (None: measured here)
    epsilon: float | None = None                        # an actor's epsilon (None: the schedule's)
    staged: tuple | None = None                         # (episode, motion) of transitions at the replay actor

    @property
    def tries(self) -> int:
        return 0 if self.labelled is None else len(self.labelled[1])


@dataclass
class CollectorModels:
    """The models a collector acts with: the DQN, its target network (initial priorities, stored future
    values) and f_a once it has started learning (None before)."""

    dqn: object
    target: object
    coordinator: object | None = None


class TrainingPolicy:
    """Acts for the trainer: the DQN's Q-maps, epsilon-greedy by stage, the coordinator in stage 3.

    It takes the simulator (a privileged policy) to try motions for labels and, in an ``oracle`` stage,
    to let the heuristic oracle act; what it shows the DQN is only what a real robot sees."""

    name = "dqn-training"

    def __init__(self, collector: "Collector"):
        self.c = collector
        self.c_g = 0
        self.last = None
        self.oracle = None
        self.sim = None
        self.tries: list = []          # TryOutcome of this decision's state

    @property
    def privileged(self) -> bool:
        stage = self.c.schedule.stage
        return stage.kind == "oracle" or stage.labels or stage.oracle_tries > 0

    def reset(self, context) -> None:
        self.c_g, self.last, self.tries = 0, None, []
        self.sim = context.simulator
        stage = self.c.schedule.stage
        if stage.kind == "oracle" or stage.oracle_tries > 0:
            from iosg_cli.policy.heuristic import HeuristicPolicy

            self.oracle = self.oracle or HeuristicPolicy()
            self.oracle.reset(context)

    def act(self, obs):
        from iosg_cli.policy.coordinator import decide

        c = self.c
        stage = c.schedule.stage
        d = decide(c.models.dqn, obs, self.c_g, c.models.coordinator, device=c.device)
        self.last = d
        if stage.kind == "oracle":              # demonstrations: the oracle acts, the DQN learns off-policy
            action = self.oracle.act(obs)
        else:
            action = self._choose(obs, d)
        self.tries = c.try_motions(self.sim, obs, d, action, self.oracle if stage.oracle_tries > 0 else None)
        return action

    def _choose(self, obs, d) -> Action:
        c = self.c
        stage = c.schedule.stage
        eps = c.schedule.epsilon()
        rng = c.rng
        K = c.models.dqn.config.num_rotations
        if stage.kind == "grasp-only":
            primitive = Primitive.GRASP
        elif rng.random() < eps:
            primitive = Primitive.GRASP if rng.random() < 0.5 else Primitive.PUSH
        elif stage.kind == "coordinator" and d.p_c is not None:
            primitive = Primitive.GRASP if d.p_c >= c.config.coordinator.tau else Primitive.PUSH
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


class Collector:
    """Rollout-side half of training: the policy above and the labelling of each motion."""

    def __init__(self, config: DQNTrainConfig, schedule: Schedule, models: CollectorModels,
                 rng: np.random.Generator, device: str = "cpu"):
        self.config = config
        self.schedule = schedule
        self.models = models
        self.rng = rng
        self.device = device
        self.push_length: float | None = None
        self.policy = TrainingPolicy(self)
        self._future_cache = None            # (observation, value): a state's value, computed once

    def bind(self, env) -> None:
        """The simulator the episodes run in (its push length labels the push rewards)."""
        self.push_length = env.config.primitives.push_length

    # ------------------------------------------------------------ tries
    def plan_tries(self, obs, d, executed: Action, oracle=None) -> list[tuple[Action, str]]:
        """The motions to try on this state (the executed one left out: it is recorded with its outcome)."""
        from iosg_cli.tasks.tries import distinct_best

        stage = self.schedule.stage
        lab = self.config.labels
        K = d.q_grasp.shape[0]
        depth = d.depth if d.depth is not None else np.nan_to_num(obs.heightmaps.depth, nan=0.0)
        occupied = depth > 0.01
        plan: list[tuple[Action, str]] = []
        if stage.labels:
            for r, i, j in distinct_best(d.q_grasp, lab.best_grasps, lab.min_distance_px, occupied):
                plan.append((Action(Primitive.GRASP, r, i, j, K), "best"))
            for region, n, source in ((d.target_mask & occupied, lab.target_grasps, "target"),
                                      (occupied & ~d.target_mask, lab.object_grasps, "object")):
                rows, cols = np.nonzero(region)
                for _ in range(n if len(rows) else 0):
                    k = int(self.rng.integers(len(rows)))
                    plan.append((Action(Primitive.GRASP, int(self.rng.integers(K)), int(rows[k]), int(cols[k]), K),
                                 source))
            for r, i, j in distinct_best(d.q_push, lab.pushes, lab.min_distance_px):
                plan.append((Action(Primitive.PUSH, r, i, j, K), "push"))
        if oracle is not None and oracle.env is not None and oracle.env.target is not None:
            for cand in oracle.grasp_candidates(depth)[: stage.oracle_tries]:
                plan.append((cand.action, "oracle"))
        seen, unique = {executed}, []
        for action, source in plan:
            if action not in seen:
                seen.add(action)
                unique.append((action, source))
        return unique

    def try_motions(self, sim, obs, d, executed: Action, oracle=None) -> list:
        """The planned tries executed in the simulator and undone (none without a simulator)."""
        from iosg_cli.tasks.tries import simulated_tries

        if sim is None:
            return []
        truth = sim.truth()
        plan = self.plan_tries(obs, d, executed, oracle)
        plan += self.plan_scan(sim, truth, d, executed, {a for a, _ in plan})
        return simulated_tries(sim, plan, obs.heightmaps.depth, truth) if plan else []

    def plan_scan(self, sim, truth, d, executed: Action, planned: set) -> list[tuple[Action, str]]:
        """A scan of the visible target (``labels.scan_*``) on ``labels.scan_fraction`` of the states."""
        from iosg_cli.tasks.rewards import visible_target
        from iosg_cli.tasks.tries import scan_grasps

        lab = self.config.labels
        stage = self.schedule.stage
        if not (stage.labels and stage.scan and lab.scan_fraction > 0 and sim.target is not None):
            return []
        if self.rng.random() >= lab.scan_fraction:
            return []
        K = d.q_grasp.shape[0]
        actions = scan_grasps(visible_target(truth), K, self.rng, lab.scan_stride_px, lab.scan_margin_px,
                              lab.scan_rotations)
        skip = planned | {executed}
        return [(a, "scan") for a in actions if a not in skip]

    # ------------------------------------------------------------ labelling one motion
    def collect(self, tr, initial_priorities: bool = False) -> StepData:
        """Everything the learner needs from one motion: its transition (and priority, for actors), the
        labelled tries, a demonstration, coordinator samples and the log fields."""
        from iosg_cli.policy.coordinator import grasp_sample
        from iosg_cli.tasks.rewards import grasp_label, label_reward
        from iosg_cli.tasks.tries import scene_changed

        policy = self.policy
        d = policy.last
        stage = self.schedule.stage
        action = tr.action
        obs, nxt = tr.observation, tr.next_observation
        reward = label_reward("coordination", action, tr.result, tr.truth_before, tr.truth_after,
                              obs.heightmaps.depth, nxt.heightmaps.depth, obs.workspace, self.push_length)
        ended = bool(tr.result.grasped_target or (tr.truth_after is not None and tr.truth_after.target_id is None))
        changed = tr.result.grasped is not None or scene_changed(obs.heightmaps.depth, nxt.heightmaps.depth,
                                                                 self.config.change_pixels)
        data = StepData(primitive=action.primitive.value, reward=float(reward),
                        p_c=float(d.p_c) if d is not None and d.p_c is not None else float("nan"), changed=changed)
        if not tr.result.valid:                  # a motion the simulator got wrong teaches nothing
            return data
        transition = self.transition(obs, action, reward, nxt, ended or not changed)
        data.transitions.append((transition, self.priority(transition, d) if initial_priorities else None))
        items = [(np.array([int(t.action.primitive == Primitive.GRASP), t.action.r, t.action.i, t.action.j], np.int64),
                  t.reward, t.held_target, t.source) for t in policy.tries]
        if stage.kind == "oracle" and policy.oracle is not None:
            data.demo = transition["action"].copy()
            for tried, held in policy.oracle.grasp_tries:
                if tried != action:
                    items.append((np.array([1, tried.r, tried.i, tried.j], np.int64),
                                  grasp_label(held, tr.truth_before, tried), bool(held), "oracle"))
        if items or data.demo is not None:
            data.labelled = (transition["state"], items)
        if d is not None:
            for a, _, held, source in items:
                if a[0] == 1 and source in COORDINATOR_SOURCES:
                    data.tried_grasps.append((*grasp_sample(d, int(a[1]), int(a[2]), int(a[3])), int(held)))
        if action.primitive == Primitive.GRASP:
            data.grasped_target = int(tr.result.grasped_target)
            if d is not None:                    # features and m_t of the grasp executed, with its label
                data.grasp = (*grasp_sample(d, action.r, action.i, action.j), data.grasped_target)
                if d.p_c is not None and (action.r, action.i, action.j) == d.grasp:
                    data.coord_hit = int((d.p_c >= self.config.coordinator.tau) == bool(data.grasped_target))
        return data

    def transition(self, obs, action: Action, reward: float, nxt, no_future: bool) -> dict:
        """A replay transition; ``done`` means no future value (the episode ended or nothing changed)."""
        from iosg_cli.policy.coordinator import similarity_input
        from iosg_cli.train.replay import compact_state

        def state(o):
            return compact_state(o.heightmaps.color, o.heightmaps.depth, similarity_input(o))

        current = state(obs)
        tr = {"state": current, "next_state": current if nxt is obs else state(nxt),
              "action": np.array([int(action.primitive == Primitive.GRASP), action.r, action.i, action.j], np.int64),
              "reward": float(reward), "done": bool(no_future)}
        if self.config.stored_future:
            tr["future"] = 0.0 if no_future else self._future(nxt, tr["next_state"])
        return tr

    def priority(self, transition: dict, d) -> float | None:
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
            future = future_value(self.models.target, transition["next_state"],
                                  self.models.dqn if self.config.double_dqn else None)
        return abs(transition["reward"] + self.config.gamma * future - q)

    def _future(self, nxt, compact: dict) -> float:
        """The next state's value for ``stored_future``: one target-network pass per observation."""
        from iosg_cli.train.dqn_update import future_value

        cached = self._future_cache
        if cached is not None and cached[0] is nxt:
            return cached[1]
        value = future_value(self.models.target, compact, self.models.dqn if self.config.double_dqn else None)
        self._future_cache = (nxt, value)
        return value


def run_episode(env, collector, scenes: dict, scene_file: Path, motions: int, seed: int, perceive, on_step) -> None:
    """One training episode of ``collector``'s policy in ``env`` on a training scene (loaded once, kept in
    ``scenes``), every motion handed to ``on_step``."""
    from iosg_cli.rollout import rollout
    from iosg_cli.scene.loader import load_scene
    from iosg_cli.tasks import make_task

    key = str(scene_file)
    if key not in scenes:
        scenes[key] = load_scene(scene_file)
    scene = scenes[key]
    scene.max_motions = motions
    rollout(env, scene, collector.policy, make_task(scene), seed=seed, perceive=perceive, truth=env,
            num_rotations=collector.models.dqn.config.num_rotations, scene_name=scene.name, on_step=on_step)
