"""The push-grasp DQN: shapes, rotation geometry, checkpoints, and the TD learning step (real torch)."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
import torch

from iosg_cli.errors import IosgError
from iosg_cli.geometry import pixel_to_world, rotation_angle
from iosg_cli.models.checkpoint import load_checkpoint
from iosg_cli.models.dqn import DQNConfig, DQNModel, build_state, load_dqn, save_dqn
from iosg_cli.train.dqn_update import (DQNUpdateConfig, collate, executed_q, make_optimizer, make_target, sync_target,
                                       td_step, td_targets)
from iosg_cli.train.replay import compact_state
from iosg_cli.types import Workspace

K = 16


def small_model(size: int = 32, **kw) -> DQNModel:
    torch.manual_seed(0)
    return DQNModel(heightmap_size=size, **kw)


def random_states(b: int, size: int, seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    x = torch.rand(b, 5, size, size, generator=g)
    x[:, 4] *= 2.0
    return x


# ---------------------------------------------------------------- shapes and input

def test_default_model_gives_all_rotations_of_both_heads_at_full_resolution():
    model = DQNModel()
    assert model.config.num_rotations == K and model.config.trunk == "fcn"
    with torch.no_grad():
        q_push, q_grasp = model(random_states(1, 224))
    assert q_push.shape == q_grasp.shape == (1, K, 224, 224)
    assert torch.isfinite(q_push).all() and torch.isfinite(q_grasp).all()
    assert not torch.equal(q_push, q_grasp)          # two decoders, not one
    assert q_push[0, 0].std() > 0                     # a map, not a constant


def test_batch_and_other_sizes_and_resnet_trunk():
    model = small_model(40)
    with torch.no_grad():
        q_push, q_grasp = model(random_states(3, 40))
    assert q_push.shape == q_grasp.shape == (3, K, 40, 40)
    heavy = DQNModel(trunk="resnet", width=4, rotate_stride=1, num_rotations=4)
    assert heavy.num_parameters() > model.num_parameters()
    with torch.no_grad():
        q_push, _ = heavy(random_states(2, 36))
    assert q_push.shape == (2, 4, 36, 36)


def test_q_maps_gives_numpy_maps_and_restores_the_training_mode():
    model = small_model(32).train()
    state = random_states(1, 32)[0]
    q_push, q_grasp = model.q_maps(state)
    assert model.training
    assert isinstance(q_push, np.ndarray) and q_push.shape == q_grasp.shape == (K, 32, 32)
    with torch.no_grad():
        ref_push, ref_grasp = model(state[None])
    np.testing.assert_allclose(q_push, ref_push[0].numpy(), rtol=0, atol=1e-6)
    np.testing.assert_allclose(q_grasp, ref_grasp[0].numpy(), rtol=0, atol=1e-6)
    batch_push, _ = model.q_maps(random_states(2, 32), device="cpu")
    assert batch_push.shape == (2, K, 32, 32)


def test_build_state_channels_and_fixed_normalisation():
    rng = np.random.default_rng(0)
    color = rng.integers(0, 256, (6, 7, 3), dtype=np.uint8)
    depth = rng.uniform(0, 0.3, (6, 7)).astype(np.float32)
    depth[0, 0], depth[1, 1], depth[2, 2] = np.nan, -0.01, 0.9
    sim = rng.uniform(0, 1, (6, 7)).astype(np.float32)
    sim[3, 3] = np.nan
    x = build_state(color, depth, sim)
    assert x.dtype == torch.float32 and x.shape == (5, 6, 7)
    assert torch.isfinite(x).all()
    np.testing.assert_allclose(x[1:4].numpy(), np.moveaxis(color, 2, 0) / 255.0, atol=1e-7)
    assert x[0, 3, 3] == 0 and x[0, 4, 4] == pytest.approx(sim[4, 4])
    assert x[4, 0, 0] == 0 and x[4, 1, 1] == 0 and x[4, 2, 2] == pytest.approx(4.0)   # NaN, below table, clipped
    assert x[4, 4, 5] == pytest.approx(depth[4, 5] / 0.1)
    with pytest.raises(ValueError, match="similarity"):
        build_state(color, depth, sim[:, :5])


# ---------------------------------------------------------------- rotation geometry

@pytest.mark.parametrize("pixel", [(0, 0), (47, 47), (2, 45), (10, 30), (24, 23)])
def test_a_marker_comes_back_at_its_pixel_for_every_rotation(pixel):
    model = small_model(48, rotate_stride=1)
    x = torch.zeros(1, 5, 48, 48)
    x[0, 0, pixel[0], pixel[1]] = 1.0
    back = model.unrotate(model.rotate(x), 48, 48)        # (K, 5, 48, 48), corners included
    for r in range(K):
        assert divmod(int(back[r, 0].argmax()), 48) == pixel, f"rotation {r}"


def test_markers_come_back_on_a_non_square_heightmap():
    model = small_model(48, rotate_stride=1)
    x = torch.zeros(4, 5, 40, 56)
    pixels = [(0, 0), (39, 55), (5, 50), (20, 10)]
    for b, (i, j) in enumerate(pixels):
        x[b, 0, i, j] = 1.0
    back = model.unrotate(model.rotate(x), 40, 56).reshape(4, K, 5, 40, 56)
    for b, pixel in enumerate(pixels):
        assert all(divmod(int(back[b, r, 0].argmax()), 56) == pixel for r in range(K)), pixel


def test_a_block_comes_back_at_its_centroid_with_the_default_pooling():
    model = small_model(64)                               # rotate_stride 2
    x = torch.zeros(1, 5, 64, 64)
    x[0, 0, 8:12, 44:48] = 1.0                            # centroid (9.5, 45.5)
    back = model.unrotate(model.rotate(x), 64, 64)[:, 0]
    ii, jj = torch.meshgrid(torch.arange(64.0), torch.arange(64.0), indexing="ij")
    mass = back.sum((1, 2))
    ci, cj = (back * ii).sum((1, 2)) / mass, (back * jj).sum((1, 2)) / mass
    assert torch.allclose(ci, torch.full_like(ci, 9.5), atol=0.5)
    assert torch.allclose(cj, torch.full_like(cj, 45.5), atol=0.5)


def test_rotation_r_puts_the_world_direction_theta_r_along_the_canvas_plus_column_axis():
    """A ray of high S from the centre along world yaw theta_r appears along +column from the canvas centre."""
    size = 63
    ws = Workspace(x=(0.0, 0.126), y=(0.0, 0.126), z=(0.0, 0.4), resolution=0.002)
    model = small_model(size, rotate_stride=1)
    cx, cy = pixel_to_world((size - 1) / 2, (size - 1) / 2, ws)
    ii, jj = np.meshgrid(np.arange(size), np.arange(size), indexing="ij")
    wx, wy = pixel_to_world(ii, jj, ws)
    for r in range(K):
        theta = rotation_angle(r, K)
        dx, dy = wx - cx, wy - cy
        along, across = dx * math.cos(theta) + dy * math.sin(theta), -dx * math.sin(theta) + dy * math.cos(theta)
        ray = (along > 0.01) & (along < 0.05) & (np.abs(across) < 0.0015)
        x = torch.zeros(1, 5, size, size)
        x[0, 0] = torch.from_numpy(ray.astype(np.float32))
        canvas = model.rotate(x, torch.tensor([r]))[0, 0]
        p = canvas.shape[-1]
        rows, cols = torch.nonzero(canvas > 0.3, as_tuple=True)
        u, v = cols.float() - (p - 1) / 2, rows.float() - (p - 1) / 2
        assert u.min() > 0, f"rotation {r}: part of the ray lies left of the centre"
        assert v.abs().max() <= 1.5, f"rotation {r}: the ray leaves the centre row (max offset {v.abs().max()})"
        assert u.max() - u.min() > 15


def test_rotated_forward_equals_the_slice_of_the_all_rotation_forward():
    model = small_model(40)
    states = random_states(3, 40, seed=1)
    rotations = torch.tensor([0, 5, 13])
    with torch.no_grad():
        all_push, all_grasp = model(states)
        one_push, one_grasp = model(states, rotations=rotations)
    assert one_push.shape == (3, 40, 40)
    for b, r in enumerate(rotations.tolist()):
        torch.testing.assert_close(one_push[b], all_push[b, r], rtol=1e-5, atol=1e-5)
        torch.testing.assert_close(one_grasp[b], all_grasp[b, r], rtol=1e-5, atol=1e-5)
    with pytest.raises(ValueError, match="rotations"):
        model(states, rotations=torch.tensor([0, 16, 1]))


# ---------------------------------------------------------------- checkpoints

def test_checkpoint_round_trips_exactly_by_folder_and_run_folder(tmp_path):
    model = small_model(32, width=8, dilations=(1, 2))
    save_dqn(model, tmp_path / "ckpt")
    config = json.loads((tmp_path / "ckpt" / "config.json").read_text())
    assert config["type"] == "iosg-dqn" and config["width"] == 8 and config["dilations"] == [1, 2]
    loaded = load_checkpoint(tmp_path / "ckpt", "iosg-dqn", DQNModel)
    assert loaded.config == model.config
    for (name, a), (_, b) in zip(model.state_dict().items(), loaded.state_dict().items()):
        assert torch.equal(a, b), name
    state = random_states(1, 32)[0]
    np.testing.assert_array_equal(model.q_maps(state)[1], loaded.q_maps(state)[1])
    run = tmp_path / "run"
    model.save_pretrained(run / "checkpoints" / "00000007")         # plain save_pretrained keeps the type tag
    (run / "checkpoints" / "last").write_text("00000007\n")
    assert torch.equal(load_dqn(run).push_net.out.weight, model.push_net.out.weight)


def test_tampered_or_truncated_checkpoints_are_refused(tmp_path):
    model = small_model(32, width=8)
    folder = save_dqn(model, tmp_path / "ckpt")
    config_file, weights = folder / "config.json", folder / "model.safetensors"
    original = config_file.read_text()

    def expect(match, **changes):
        config_file.write_text(json.dumps({**json.loads(original), **changes}))
        with pytest.raises(IosgError, match=match):
            load_checkpoint(folder, "iosg-dqn", DQNModel)

    expect("expected 'iosg-dqn'", type="tsn")
    expect("do not fit", width=16)
    expect("not describe a valid iosg-dqn", trunk="densenet")
    config_file.write_text(original)
    data = weights.read_bytes()
    weights.write_bytes(data[: len(data) // 2])
    with pytest.raises(IosgError, match="corrupted or truncated"):
        load_checkpoint(folder, "iosg-dqn", DQNModel)


def test_config_refuses_bad_values():
    with pytest.raises(ValueError, match="trunk"):
        DQNConfig(trunk="vgg").validate()
    with pytest.raises(ValueError, match="rotate_stride"):
        DQNModel(rotate_stride=0)
    assert DQNConfig(**json.loads(json.dumps(DQNConfig().to_dict()))).validate() == DQNConfig().validate()


# ---------------------------------------------------------------- learning step

def _batch(size: int, dones) -> dict:
    states, nexts = random_states(4, size, seed=2), random_states(4, size, seed=3)
    return {"state": states, "next_state": nexts,
            "action": torch.tensor([[0, 3, 5, 7], [1, 12, 20, 2], [0, 15, 0, 31], [1, 0, 31, 31]]),
            "reward": torch.tensor([0.5, 1.0, 0.0, 0.25]), "done": torch.tensor(dones)}


def test_td_targets_are_the_reward_when_done_and_bootstrap_from_both_heads_otherwise():
    target = make_target(small_model(32))
    batch = _batch(32, [True, False, True, False])
    y = td_targets(target, batch["reward"], batch["next_state"], batch["done"], 0.5)
    assert y[0] == 0.5 and y[2] == 0.0
    with torch.no_grad():
        q_push, q_grasp = target(batch["next_state"])
    for b in (1, 3):
        best = max(float(q_push[b].max()), float(q_grasp[b].max()))
        assert float(y[b]) == pytest.approx(float(batch["reward"][b]) + 0.5 * best, abs=1e-5)
    all_done = td_targets(target, batch["reward"], batch["next_state"], torch.ones(4, dtype=torch.bool), 0.5)
    assert torch.equal(all_done, batch["reward"])


def test_double_dqn_values_the_online_networks_choice_with_the_target_network():
    target = make_target(small_model(32))
    torch.manual_seed(7)
    online = DQNModel(heightmap_size=32)          # other weights: its best action differs from the target's
    batch = _batch(32, [False, False, True, False])
    plain = td_targets(target, batch["reward"], batch["next_state"], batch["done"], 0.5)
    double = td_targets(target, batch["reward"], batch["next_state"], batch["done"], 0.5, online_model=online)
    same = td_targets(target, batch["reward"], batch["next_state"], batch["done"], 0.5, online_model=target)
    assert torch.allclose(same, plain)
    with torch.no_grad():
        tp, tg = target(batch["next_state"])
        op, og = online(batch["next_state"])
    for b in (0, 1, 3):
        flat_t, flat_o = torch.cat([tp[b].flatten(), tg[b].flatten()]), torch.cat([op[b].flatten(), og[b].flatten()])
        expected = float(batch["reward"][b]) + 0.5 * float(flat_t[flat_o.argmax()])
        assert float(double[b]) == pytest.approx(expected, abs=1e-5)
        assert float(double[b]) <= float(plain[b]) + 1e-6
    assert float(double[2]) == float(batch["reward"][2])
    assert bool((double < plain - 1e-6).any())     # a real difference, not the plain maximum again


def test_executed_q_reads_the_executed_primitive_rotation_and_pixel():
    model = small_model(32)
    batch = _batch(32, [False] * 4)
    with torch.no_grad():
        q = executed_q(model, batch["state"], batch["action"])
        q_push, q_grasp = model(batch["state"])
    for b, (prim, r, i, j) in enumerate(batch["action"].tolist()):
        ref = (q_push if prim == 0 else q_grasp)[b, r, i, j]
        assert float(q[b]) == pytest.approx(float(ref), abs=1e-5)


def test_td_steps_on_one_repeated_batch_lower_the_loss():
    model = small_model(32)
    with torch.inference_mode():          # the cached rotation grids must stay usable for training
        model(random_states(1, 32))
    model(random_states(1, 32))[0].sum().backward()
    target = make_target(model)
    cfg = DQNUpdateConfig()
    optimizer = make_optimizer(model, cfg)
    batch = _batch(32, [True, False, True, False])
    weights = np.array([1.0, 0.5, 1.0, 0.8], np.float32)
    losses = [td_step(model, target, optimizer, batch, cfg, weights)["loss"] for _ in range(30)]
    assert losses[-1] < 0.2 * losses[0], losses
    out = td_step(model, target, optimizer, batch, cfg)
    assert out["td_errors"].shape == (4,) and np.isfinite(out["td_errors"]).all()
    np.testing.assert_allclose(out["td_errors"], out["target"] - out["q"], atol=1e-6)
    assert any(not torch.equal(a, b) for a, b in zip(model.parameters(), target.parameters()))
    sync_target(model, target)
    assert all(torch.equal(a, b) for a, b in zip(model.parameters(), target.parameters()))
    assert not any(p.requires_grad for p in target.parameters())


def test_grasp_symmetry_also_fits_the_opposite_rotation():
    torch.manual_seed(0)
    model = small_model(32)
    target = make_target(model)
    batch = _batch(32, [True, True, True, True])        # targets are the rewards: 0.5, 1.0, 0.0, 0.25
    k = model.config.num_rotations
    mirrored = batch["action"].clone()
    mirrored[:, 1] = (mirrored[:, 1] + k // 2) % k
    grasps = batch["action"][:, 0] == 1

    def opposite_error(m):
        with torch.no_grad():
            q = executed_q(m, batch["state"], mirrored)
        return float((q[grasps] - batch["reward"][grasps]).abs().mean())

    results = {}
    for symmetric in (False, True):
        torch.manual_seed(1)
        m = small_model(32)
        cfg = DQNUpdateConfig(grasp_symmetry=symmetric)
        optimizer = make_optimizer(m, cfg)
        for _ in range(100):
            out = td_step(m, target, optimizer, batch, cfg)
        assert out["td_errors"].shape == (4,)          # errors of the sampled transitions only
        results[symmetric] = opposite_error(m)
    assert results[True] < 0.4 * results[False], results


def test_collate_builds_states_from_compact_replay_parts():
    rng = np.random.default_rng(0)
    color = rng.integers(0, 256, (32, 32, 3), dtype=np.uint8)
    depth = rng.uniform(0, 0.2, (32, 32)).astype(np.float32)
    sim = rng.uniform(0, 1, (32, 32)).astype(np.float32)
    parts = compact_state(color, depth, sim)
    tr = {"state": parts, "next_state": parts, "action": np.array([1, 2, 3, 4]), "reward": 0.5, "done": False}
    batch = collate([tr, tr])
    assert batch["state"].shape == (2, 5, 32, 32) and batch["action"].dtype == torch.int64
    torch.testing.assert_close(batch["state"][0], build_state(color, depth, sim), atol=3e-3, rtol=0)
    model = small_model(32)
    out = td_step(model, make_target(model), make_optimizer(model, DQNUpdateConfig()), [tr, tr], DQNUpdateConfig())
    assert out["td_errors"].shape == (2,)


def test_importing_the_dqn_modules_leaves_pybullet_out():
    code = ("import sys, iosg_cli.models.dqn, iosg_cli.train.dqn_update, iosg_cli.train.replay; "
            "assert 'pybullet' not in sys.modules, 'pybullet imported'")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_loading_a_dqn_makes_cpu_math_flush_denormals():
    # trained weights drive activations into the denormal range, where CPU convolutions get several
    # times slower: loading a model turns flush-to-zero on (a fresh process, as a user's would be)
    import subprocess
    import sys

    code = ("import torch\n"
            "before = (torch.tensor([1e-40]) * 1.0).item()\n"
            "from iosg_cli.policy.coordinator import load_bundle\n"
            "load_bundle('zoo:coordination-default', 'coordinator')\n"
            "after = (torch.tensor([1e-40]) * 1.0).item()\n"
            "print(before > 0, after == 0)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["True", "True"]


def test_stored_future_values_replace_the_target_pass_and_match_it_when_fresh():
    from iosg_cli.train.dqn_update import future_value

    target = make_target(small_model(32))
    batch = _batch(32, [False, False, True, False])
    fresh = td_targets(target, batch["reward"], batch["next_state"], batch["done"], 0.5)
    futures = [future_value(target, batch["next_state"][b].numpy()) for b in range(4)]
    transitions = [{"state": batch["state"][b].numpy(), "next_state": batch["next_state"][b].numpy(),
                    "action": batch["action"][b].numpy(), "reward": float(batch["reward"][b]),
                    "done": bool(batch["done"][b]), "future": futures[b]} for b in range(4)]
    model = small_model(32)
    cfg = DQNUpdateConfig(stored_future=True)
    out = td_step(model, target, make_optimizer(model, cfg), transitions, cfg)
    assert np.allclose(out["target"], fresh.numpy(), atol=1e-5)       # same targets while the values are fresh
    stale = [dict(t, future=10.0) for t in transitions]                 # the stored values are what is used
    out = td_step(model, target, make_optimizer(model, cfg), stale, cfg)
    expected = [float(batch["reward"][b]) + (0.0 if bool(batch["done"][b]) else 5.0) for b in range(4)]
    assert np.allclose(out["target"], expected, atol=1e-5)
    with pytest.raises(ValueError, match="future"):
        td_step(model, target, make_optimizer(model, cfg), [{k: v for k, v in t.items() if k != "future"}
                                                            for t in transitions], cfg)
