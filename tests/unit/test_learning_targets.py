"""Learning targets that tell success from failure (VPG / GTI): no future value for a motion that changed nothing."""

import numpy as np
import pytest
import torch

from iosg_cli.env import MotionOutcome, StepResult
from iosg_cli.models.dqn import DQNModel
from iosg_cli.rollout import Transition
from iosg_cli.tasks.tries import scene_changed
from iosg_cli.train.collector import Collector, CollectorModels
from iosg_cli.train.dqn_config import DQNTrainConfig, StageConfig
from iosg_cli.train.dqn_update import DQNUpdateConfig, td_loss
from iosg_cli.train.schedule import Schedule
from iosg_cli.types import (Action, CameraInfo, GroundTruth, Heightmaps, Observation, Primitive,
                            Workspace)

H = 32


def _obs(depth: np.ndarray) -> Observation:
    ws = Workspace(resolution=0.448 / H)
    color = np.full((H, H, 3), 90, np.uint8)
    hms = Heightmaps(color, depth.astype(np.float32), np.zeros((H, H), np.int64))
    cam = CameraInfo(H, H, 100.0, 100.0, H / 2, H / 2, np.eye(4))
    return Observation(np.zeros((H, H, 3), np.uint8), np.zeros((H, H), np.float32), cam, hms, ws,
                       similarity=(depth > 0.01).astype(np.float32))


def _truth(depth: np.ndarray, target: bool = True) -> GroundTruth:
    seg = np.where(depth > 0.01, 7, -1)
    return GroundTruth(seg, seg, 7 if target else None, depth > 0.01, [7])


def _config(stored_future: bool) -> DQNTrainConfig:
    stage = StageConfig(name="s", labels=False)
    return DQNTrainConfig(stages=[stage], dqn={"width": 4, "num_rotations": 4, "rotate_stride": 2,
                                               "heightmap_size": H},
                          stored_future=stored_future, change_pixels=20)


def _collector(cfg: DQNTrainConfig) -> Collector:
    torch.manual_seed(0)
    dqn = DQNModel(**cfg.dqn)
    with torch.no_grad():                    # a model that thinks every scene is worth a lot
        dqn.grasp_net.out.bias.fill_(3.0)
        dqn.push_net.out.bias.fill_(3.0)
    collector = Collector(cfg, Schedule(cfg.stages), CollectorModels(dqn, dqn), np.random.default_rng(0))
    collector.push_length = 0.1
    return collector


def _step(collector, action, depth_before, depth_after, grasped_target=False, grasped=None):
    obs, nxt = _obs(depth_before), _obs(depth_after)
    result = StepResult(action, MotionOutcome(action.primitive.value, np.zeros(3), np.zeros(3)),
                        grasped=grasped, grasped_target=grasped_target)
    truth_after = _truth(depth_after, target=not grasped_target)
    tr = Transition(0, obs, action, result, nxt, _truth(depth_before), truth_after, {}, False, False)
    return collector.collect(tr)


def _target(collector, data) -> float:
    (transition, _), = data.transitions
    cfg = collector.config
    ucfg = DQNUpdateConfig(gamma=cfg.gamma, stored_future=cfg.stored_future)
    out = td_loss(collector.models.dqn, collector.models.target, [transition], ucfg)
    return float(out["target"][0])


def _block(depth_shape=(H, H), box=(10, 20, 10, 20), height=0.05):
    d = np.zeros(depth_shape, np.float32)
    d[box[0]:box[1], box[2]:box[3]] = height
    return d


@pytest.mark.parametrize("stored_future", [False, True])
def test_a_failed_grasp_that_changed_nothing_is_worth_its_reward_exactly(stored_future):
    collector = _collector(_config(stored_future))
    depth = _block()
    on_target = Action(Primitive.GRASP, 1, 15, 15, 4)
    data = _step(collector, on_target, depth, depth.copy())
    assert not data.changed and data.transitions[0][0]["done"]
    assert _target(collector, data) == pytest.approx(0.5, abs=0.0)
    off = Action(Primitive.GRASP, 1, 2, 2, 4)
    assert _target(collector, _step(collector, off, depth, depth.copy())) == 0.0


@pytest.mark.parametrize("stored_future", [False, True])
def test_a_success_is_worth_more_than_every_failure(stored_future):
    collector = _collector(_config(stored_future))
    depth = _block()
    grasp = Action(Primitive.GRASP, 1, 15, 15, 4)
    success = _target(collector, _step(collector, grasp, depth, np.zeros_like(depth), True, "target"))
    assert success == 1.0
    failures = []
    for after in (depth.copy(), depth + 0.002):             # nothing moved, or less than the change test sees
        failures.append(_target(collector, _step(collector, grasp, depth, after)))
    moved = _block(box=(4, 14, 4, 14))                       # a failed grasp that knocked the target aside
    failures.append(_target(collector, _step(collector, grasp, depth, moved)))
    assert max(failures[:2]) == 0.5 and success > max(failures[:2])
    # a failure that changed the scene bootstraps, from a reward of 0.5 or 0
    assert failures[2] >= 0.5


def test_a_push_that_moved_things_bootstraps_and_one_that_did_not_does_not():
    collector = _collector(_config(False))
    depth = _block()
    push = Action(Primitive.PUSH, 0, 15, 5, 4)
    still = _step(collector, push, depth, depth.copy())
    assert still.transitions[0][0]["done"] and _target(collector, still) == still.reward
    moved = _step(collector, push, depth, _block(box=(10, 20, 14, 24)))
    assert moved.changed and not moved.transitions[0][0]["done"]
    assert _target(collector, moved) > moved.reward          # gamma * max Q(s') > 0 for this model


def test_the_change_test_counts_pixels_that_moved_more_than_a_centimetre():
    a = np.zeros((20, 20), np.float32)
    b = a.copy()
    b[:5, :5] = 0.02                                          # 25 pixels up by 2 cm
    assert scene_changed(a, b, min_pixels=25) and not scene_changed(a, b, min_pixels=26)
    assert not scene_changed(a, a + 0.009, min_pixels=1)
    b[0, 0] = np.nan                                          # NaN depth counts as table: 24 changed
    assert scene_changed(a, b, min_pixels=24) and not scene_changed(a, b, min_pixels=25)
    with pytest.raises(ValueError):
        scene_changed(a, np.zeros((3, 3)))


def test_the_planned_tries_cover_each_source_once_and_leave_the_executed_motion_out():
    from iosg_cli.policy.coordinator import Decision
    from iosg_cli.train.dqn_config import LabelConfig

    cfg = _config(False)
    cfg.labels = LabelConfig(best_grasps=3, target_grasps=2, object_grasps=1, pushes=1, min_distance_px=4)
    cfg.stages[0].labels = True
    collector = _collector(cfg)
    depth = _block(box=(4, 28, 4, 28))
    mask = np.zeros((H, H), bool)
    mask[10:20, 10:20] = True                                   # where S sees the target
    q_grasp = np.zeros((4, H, H), np.float32)
    q_grasp[1, 12, 12], q_grasp[2, 20, 24], q_grasp[0, 6, 6] = 0.9, 0.8, 0.7
    q_push = np.zeros((4, H, H), np.float32)
    q_push[3, 8, 20] = 0.6
    d = Decision(q_push, q_grasp, (3, 8, 20), (1, 12, 12), np.zeros(5, np.float32), np.zeros((61, 61)), mask,
                 None, depth)
    executed = Action(Primitive.GRASP, 1, 12, 12, 4)            # the model's best grasp is executed
    plan = collector.plan_tries(_obs(depth), d, executed)
    sources = [s for _, s in plan]
    assert executed not in [a for a, _ in plan]
    assert sources.count("best") == 2 and sources.count("target") <= 2 and sources.count("push") == 1
    for action, source in plan:
        if source == "target":
            assert mask[action.i, action.j]
        if source == "object":
            assert not mask[action.i, action.j] and depth[action.i, action.j] > 0.01
    cfg.stages[0].labels = False                                # a stage without dense labels tries nothing
    assert collector.plan_tries(_obs(depth), d, executed) == []
