"""Dense labels: the label store, augmentation by rotation and shift, the label and margin losses."""

import math

import numpy as np
import pytest
import torch

from iosg_cli import geometry
from iosg_cli.errors import IosgError
from iosg_cli.models.dqn import DQNModel
from iosg_cli.tasks.tries import distinct_best
from iosg_cli.train.augment import rotate_state, shift_state
from iosg_cli.train.dqn_update import DQNUpdateConfig, executed_q, learning_step, margin_loss
from iosg_cli.train.labels import LabelStore
from iosg_cli.train.replay import compact_state
from iosg_cli.types import Action, Primitive, Workspace

H = 32


def _state(seed=0, marker=None):
    rng = np.random.default_rng(seed)
    depth = np.zeros((H, H), np.float32)
    if marker is not None:
        depth[marker] = 0.05
    color = rng.integers(0, 255, (H, H, 3)).astype(np.uint8)
    return compact_state(color, depth, (depth > 0).astype(np.float32))


def test_the_store_balances_outcomes_and_drops_items_of_reused_states(tmp_path):
    store = LabelStore(state_capacity=3, item_capacity=100)
    first = store.add_state(_state(0))
    for k in range(30):                                  # many failures, one success
        store.add(first, [1, 0, k % H, 3], 0.0, False, "best")
    store.add(first, [1, 2, 5, 5], 1.0, True, "target")
    store.add(first, [0, 1, 4, 4], 0.5, False, "push")
    rng = np.random.default_rng(0)
    batch = store.sample(300, rng)
    held = np.mean([b["held_target"] for b in batch])
    assert 0.25 < held < 0.42                            # a third of the batches hold the target (3 groups)
    assert store.counts() == {"grasp-held": 1, "grasp-failed": 30, "push-rewarded": 1, "push-unrewarded": 0,
                              "demos": 0, "scan_tries": 0, "scan_held": 0, "scanned_states": 0}
    saved = store.save(tmp_path / "labels.npz")
    for k in range(3):                                   # the ring turns over: the first state's items go
        store.add(store.add_state(_state(k + 1)), [1, 0, 1, 1], 0.0, False, "object")
    assert store.counts()["grasp-held"] == 0 and len(store) == 3
    again = LabelStore.load(saved)
    assert len(again) == 32
    a, b = again.sample(5, np.random.default_rng(3)), LabelStore.load(saved).sample(5, np.random.default_rng(3))
    assert all(np.array_equal(x["action"], y["action"]) for x, y in zip(a, b))


def test_a_damaged_label_store_is_refused_naming_the_file(tmp_path):
    bad = tmp_path / "labels.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(IosgError) as err:
        LabelStore.load(bad)
    assert str(bad) in str(err.value) and "damaged" in str(err.value)
    with pytest.raises(IosgError):
        LabelStore.load(tmp_path / "missing.npz")


@pytest.mark.parametrize("k", [1, 2, 4, 7])
def test_rotating_a_state_moves_its_marker_and_the_action_with_it(k):
    K = 16
    state = _state(marker=(8, 22))
    rotated, action = rotate_state(state, [1, 3, 8, 22], k, K)
    assert action[1] == (3 + k) % K
    i, j = int(action[2]), int(action[3])
    assert rotated["depth"][i, j] > 0.04                 # the marker came along to the rotated pixel
    # the same physical motion: the world pose rotates about the map centre by k * 2 pi / K
    ws = Workspace(x=(0.0, H * 0.002), y=(0.0, H * 0.002), resolution=0.002)
    centre = np.array([(H - 1) / 2, (H - 1) / 2]) * 0.002
    phi = 2 * math.pi * k / K
    rot = np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])
    before = np.array(geometry.pixel_to_world(8, 22, ws)[:2])
    after = np.array(geometry.pixel_to_world(i, j, ws)[:2])
    assert np.allclose(rot @ (before - centre) + centre, after, atol=0.0015)
    assert Action(Primitive.GRASP, int(action[1]), i, j, K).theta == pytest.approx((3 * 2 * math.pi / K + phi)
                                                                                   % (2 * math.pi))


def test_a_pixel_rotated_or_shifted_off_the_map_drops_the_sample():
    state = _state(marker=(0, 0))
    assert rotate_state(state, [1, 0, 0, 0], 2, 16) is None        # a corner leaves the map when turned 45 degrees
    assert shift_state(state, [1, 0, 0, 0], -1, 0) is None
    moved, action = shift_state(state, [1, 0, 0, 0], 2, 3)
    assert tuple(action[2:]) == (2, 3) and moved["depth"][2, 3] > 0.04 and moved["depth"][0, 0] == 0


def test_distinct_best_keeps_apart_and_orders_by_value():
    q = np.zeros((4, H, H), np.float32)
    q[2, 10, 10], q[1, 11, 11], q[0, 20, 20], q[3, 5, 25] = 0.9, 0.8, 0.7, np.nan
    picks = distinct_best(q, 3, 4)
    assert picks[:2] == [(2, 10, 10), (0, 20, 20)]
    valid = np.zeros((H, H), bool)
    valid[20:, 20:] = True
    assert distinct_best(q, 1, 4, valid) == [(0, 20, 20)]


def _model():
    torch.manual_seed(0)
    return DQNModel(width=4, num_rotations=4, rotate_stride=2, heightmap_size=H)


def test_label_steps_fit_q_to_the_outcome_of_each_try():
    model = _model()
    target = _model()
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    cfg = DQNUpdateConfig(grasp_symmetry=True)
    state = _state(marker=(16, 16))
    items = [{"state": state, "action": np.array([1, 0, 16, 16]), "reward": 1.0},
             {"state": state, "action": np.array([1, 0, 3, 3]), "reward": 0.0},
             {"state": state, "action": np.array([0, 1, 16, 10]), "reward": 0.5}]
    first = learning_step(model, target, opt, cfg, labels=items)["label_loss"]
    for _ in range(150):
        last = learning_step(model, target, opt, cfg, labels=items)["label_loss"]
    assert last < 0.1 * first
    from iosg_cli.train.dqn_update import _state_tensor

    states = torch.stack([_state_tensor(state)] * 3)
    with torch.no_grad():
        q = executed_q(model, states, torch.tensor([[1, 0, 16, 16], [1, 0, 3, 3], [1, 2, 16, 16]]))
    assert q[0] > q[1] + 0.5 and abs(float(q[2] - q[0])) < 0.25      # r + K/2 fitted too (symmetry)


def test_the_margin_loss_is_zero_only_when_the_demonstration_leads_by_the_margin():
    model = _model()
    demo = [{"state": _state(marker=(16, 16)), "action": np.array([1, 0, 16, 16])}]
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    cfg = DQNUpdateConfig()
    start = float(margin_loss(model, demo, margin=0.2).detach())
    for _ in range(200):
        learning_step(model, _model(), opt, cfg, demos=demo, margin=0.2)
    end = float(margin_loss(model, demo, margin=0.2).detach())
    assert start > 0.2 and end < 0.1 * start
    with torch.no_grad():
        q_push, q_grasp = model(_state_tensor_batch(demo))
    best = q_grasp[0, 0, 16, 16]
    far = torch.cat([q_push[0].flatten(), q_grasp[0, :, :8].flatten()])
    assert float(best - far.max()) > 0.1


def _state_tensor_batch(items):
    from iosg_cli.train.dqn_update import _state_tensor

    return torch.stack([_state_tensor(t["state"]) for t in items])


# ---------------------------------------------------------------- scans

def test_a_scan_covers_the_grown_target_on_a_lattice_at_every_jaw_angle():
    from iosg_cli.tasks.tries import scan_grasps

    mask = np.zeros((H, H), bool)
    mask[10:20, 8:18] = True
    rng = np.random.default_rng(0)
    actions = scan_grasps(mask, 16, rng, stride_px=4, margin_px=0)
    pixels = {(a.i, a.j) for a in actions}
    assert all(mask[i, j] for i, j in pixels)
    assert len({i % 4 for i, _ in pixels}) == 1 and len({j % 4 for _, j in pixels}) == 1   # one lattice
    assert len(pixels) in (4, 6, 9) and len(actions) == 8 * len(pixels)                   # r in [0, K/2)
    assert {a.r for a in actions} == set(range(8)) and all(a.primitive == Primitive.GRASP for a in actions)
    grown = scan_grasps(mask, 16, np.random.default_rng(0), stride_px=4, margin_px=3, rotations=2)
    grown_pixels = {(a.i, a.j) for a in grown}
    assert len(grown_pixels) > len(pixels) and len(grown) == 2 * len(grown_pixels)
    assert any(not mask[i, j] for i, j in grown_pixels)                                    # the rim too
    assert scan_grasps(np.zeros((H, H), bool), 16, rng) == []
    with pytest.raises(ValueError):
        scan_grasps(mask, 16, rng, stride_px=0)


def test_scanned_tries_come_whole_by_state_and_stay_out_of_the_balanced_batches():
    store = LabelStore(state_capacity=4, item_capacity=200)
    plain = store.add_state(_state(0))
    store.add(plain, [1, 0, 3, 3], 0.0, False, "best")
    scanned = store.add_state(_state(1))
    for k in range(40):
        store.add(scanned, [1, k % 8, 10 + k // 8, 12], 1.0 if k < 5 else 0.5, k < 5, "scan")
    counts = store.counts()
    assert counts["grasp-failed"] == 1 and counts["grasp-held"] == 0          # scans are not in the groups
    assert (counts["scan_tries"], counts["scan_held"], counts["scanned_states"]) == (40, 5, 1)
    assert all(not b["held_target"] for b in store.sample(20, np.random.default_rng(0)))
    scans = store.sample_scans(3, np.random.default_rng(0))
    assert len(scans) == 3
    for scan in scans:
        assert len(scan["actions"]) == 40 and scan["held"].sum() == 5
        assert np.array_equal(scan["state"]["color"], _state(1)["color"])
    assert LabelStore().sample_scans(2, np.random.default_rng(0)) == []


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_an_augmented_scan_moves_every_try_as_one_sample_would_move(seed):
    from iosg_cli.train.augment import augment_scan

    K = 16
    state = _state(marker=(12, 20))
    actions = np.array([[1, r, 12, 20] for r in range(8)] + [[1, 3, 16, 16], [1, 5, 0, 0]], np.int64)
    scan = {"state": state, "actions": actions, "rewards": np.linspace(0, 1, 10, dtype=np.float32),
            "held": np.arange(10) < 3}
    out = augment_scan(scan, np.random.default_rng(seed), K, rotations=True, shift_px=0)
    k = int(np.random.default_rng(seed).integers(K))
    for a, reward in zip(out["actions"], out["rewards"]):
        original = actions[int(np.argmin(np.abs(scan["rewards"] - reward)))]
        expected = rotate_state(state, original, k, K) if k else (state, original)
        assert expected is not None and np.array_equal(a, expected[1])
    if k:
        assert out["state"]["depth"][int(out["actions"][0][2]), int(out["actions"][0][3])] > 0.04
    assert len(out["actions"]) == len(out["rewards"]) == len(out["held"]) <= 10


def test_scan_steps_rank_the_pixels_that_held_above_those_that_slipped():
    from iosg_cli.train.dqn_update import _state_tensor

    model, target = _model(), _model()
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    cfg = DQNUpdateConfig(grasp_symmetry=True)
    state = _state(marker=(16, 16))
    held_px = [(14, 12), (18, 12), (16, 11)]                 # the left side of the target holds ...
    failed_px = [(14, 20), (18, 20), (16, 21), (16, 16)]     # ... the right side and the centre slip
    pixels = np.array(held_px + failed_px)
    scan = {"state": state, "rotation": 0, "pixels": pixels,
            "rewards": np.array([1.0] * 3 + [0.5] * 4, np.float32), "held": np.arange(7) < 3}
    first = learning_step(model, target, opt, cfg, scans=[scan])["scan_loss"]
    for _ in range(200):
        last = learning_step(model, target, opt, cfg, scans=[scan])["scan_loss"]
    assert last < 0.1 * first
    with torch.no_grad():
        _, q = model(torch.stack([_state_tensor(state)]), rotations=torch.tensor([0]))
    q = q[0].numpy()
    assert min(q[i, j] for i, j in held_px) > max(q[i, j] for i, j in failed_px)
    empty = {**scan, "pixels": np.zeros((0, 2), np.int64), "rewards": np.zeros(0, np.float32),
             "held": np.zeros(0, bool)}
    assert "scan_loss" not in learning_step(model, target, opt, cfg, scans=[empty])
