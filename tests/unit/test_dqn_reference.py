"""The shipped DQN computes the same Q-maps as the code it was trained with (speed-ups change no value).

Two references, both independent of ``modeling_dqn``'s implementation:

* ``tests/data/dqn_reference_q.npz``: values of zoo:coordination-default's Q-maps on a fixed random state,
  recorded with the code as it was before the inference fast path (8192 sampled entries per head, and each
  rotation's maximum, arg-maximum and mean);
* ``reference_q_maps`` below: a frozen, purely functional copy of that code (grid_sample rotations, the fcn
  trunk and both decoders written out with ``torch.nn.functional`` over the state dict), checked against the
  recording and then compared with ``DQNModel`` on every value of the maps.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch
from torch.nn import functional as F

from iosg_cli.models.dqn import DQNModel

DATA = Path(__file__).resolve().parents[1] / "data" / "dqn_reference_q.npz"
TOLERANCE = 1e-4


def reference_state(seed: int = 1234, size: int = 224) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    state = torch.rand(5, size, size, generator=g)
    state[4] *= 2.0
    return state


# ---------------------------------------------------------------- the frozen reference (fcn trunk)

def _grids(k: int, height: int, width: int, stride: int, multiple: int):
    angles = torch.arange(k, dtype=torch.float64) * (2.0 * math.pi / k)
    canvas = int(math.ceil(math.hypot(height, width) / stride / multiple - 1e-9)) * multiple
    extent = float(canvas * stride)
    c, s = torch.cos(angles), torch.sin(angles)
    zero = torch.zeros_like(c)
    ex, ey = extent / width, extent / height
    to_canvas = torch.stack([torch.stack([c * ex, -s * ex, zero], -1), torch.stack([s * ey, c * ey, zero], -1)], 1)
    bx, by = width / extent, height / extent
    back = torch.stack([torch.stack([c * bx, s * by, zero], -1), torch.stack([-s * bx, c * by, zero], -1)], 1)
    return (canvas, F.affine_grid(to_canvas, [k, 1, canvas, canvas], align_corners=False).float(),
            F.affine_grid(back, [k, 1, height, width], align_corners=False).float())


def _decoder(sd: dict, name: str, feats: list[torch.Tensor]) -> torch.Tensor:
    x = F.relu(F.conv2d(feats[0], sd[f"{name}.mix.0.weight"], sd[f"{name}.mix.0.bias"], padding=1))
    for level, skip in enumerate(feats[1:]):
        up = F.conv_transpose2d(x, sd[f"{name}.ups.{level}.weight"], sd[f"{name}.ups.{level}.bias"], stride=2)
        x = F.relu(F.conv2d(F.relu(up) + skip, sd[f"{name}.fuse.{level}.0.weight"], sd[f"{name}.fuse.{level}.0.bias"],
                            padding=1))
    return F.conv2d(x, sd[f"{name}.out.weight"], sd[f"{name}.out.bias"])


@torch.no_grad()
def reference_q_maps(model: DQNModel, state: torch.Tensor) -> tuple[np.ndarray, np.ndarray]:
    """(K, H, W) push and grasp maps of one state (5, H, W), as the pre-fast-path code computed them."""
    c = model.config
    assert c.trunk == "fcn" and c.norm == "none"
    sd = {k: v.detach().float().cpu() for k, v in model.state_dict().items()}
    k = c.num_rotations
    _, h, w = state.shape
    canvas, to_canvas, back = _grids(k, h, w, c.rotate_stride, c.canvas_multiple)
    x = state[None].float()
    s = c.rotate_stride
    if s != 1:
        x = F.adaptive_avg_pool2d(x, (math.ceil(h / s), math.ceil(w / s)))
    x = F.grid_sample(x.expand(k, *x.shape[1:]), to_canvas, mode="bilinear", padding_mode="zeros",
                      align_corners=False)
    half = F.relu(F.conv2d(x, sd["encoder.stem.0.weight"], sd["encoder.stem.0.bias"], stride=2, padding=1))
    deep = F.relu(F.conv2d(half, sd["encoder.down.0.weight"], sd["encoder.down.0.bias"], stride=2, padding=1))
    for b, d in enumerate(c.dilations):
        deep = F.relu(F.conv2d(deep, sd[f"encoder.blocks.{b}.conv.weight"], sd[f"encoder.blocks.{b}.conv.bias"],
                               padding=d, dilation=d) + deep)
    feats = [deep, half]
    q = torch.cat([_decoder(sd, "push_net", feats), _decoder(sd, "grasp_net", feats)], 1)
    q = F.grid_sample(q, back, mode="bilinear", padding_mode="border", align_corners=False)
    return q[:, 0].numpy(), q[:, 1].numpy()


# ---------------------------------------------------------------- tests

@pytest.fixture(scope="module")
def shipped():
    from iosg_cli.policy.coordinator import load_bundle

    dqn, _ = load_bundle("zoo:coordination-default", None)
    return dqn


@pytest.fixture(scope="module")
def recorded():
    return dict(np.load(DATA))


@pytest.fixture(scope="module")
def frozen(shipped, recorded):
    return reference_q_maps(shipped, reference_state(int(recorded["seed"])))


def _check_against_recording(q_push: np.ndarray, q_grasp: np.ndarray, rec: dict) -> None:
    idx = rec["indices"]
    for name, q in (("push", q_push), ("grasp", q_grasp)):
        assert q.shape == (16, 224, 224)
        np.testing.assert_allclose(q.ravel()[idx], rec[f"{name}_values"], rtol=0, atol=TOLERANCE, err_msg=name)
        flat = q.reshape(16, -1)
        np.testing.assert_allclose(flat.max(1), rec[f"{name}_max"], rtol=0, atol=TOLERANCE, err_msg=name)
        np.testing.assert_allclose(flat.astype(np.float64).mean(1), rec[f"{name}_mean"], rtol=0, atol=TOLERANCE)
        at_recorded_peak = flat[np.arange(16), rec[f"{name}_argmax"]]
        np.testing.assert_allclose(at_recorded_peak, rec[f"{name}_max"], rtol=0, atol=TOLERANCE, err_msg=name)


def test_the_frozen_reference_reproduces_the_recorded_maps(frozen, recorded):
    _check_against_recording(*frozen, recorded)


def test_the_shipped_dqn_gives_the_recorded_q_maps(shipped, recorded):
    q_push, q_grasp = shipped.q_maps(reference_state(int(recorded["seed"])))
    _check_against_recording(q_push, q_grasp, recorded)


def test_the_shipped_dqn_matches_the_frozen_reference_on_every_value(shipped, frozen, recorded):
    state = reference_state(int(recorded["seed"]))
    q_push, q_grasp = shipped.q_maps(state)
    ref_push, ref_grasp = frozen
    assert float(np.abs(q_push - ref_push).max()) < TOLERANCE
    assert float(np.abs(q_grasp - ref_grasp).max()) < TOLERANCE
    with torch.no_grad():                                # the batched forward agrees as well
        b_push, b_grasp = shipped(torch.stack([state, state]))
    assert float((b_push[1] - torch.from_numpy(ref_push)).abs().max()) < TOLERANCE
    assert float((b_grasp[0] - torch.from_numpy(ref_grasp)).abs().max()) < TOLERANCE


@pytest.mark.parametrize("config,size", [({}, 40), ({"rotate_stride": 1, "num_rotations": 8}, 36),
                                         ({"dilations": (1, 2), "width": 8}, (40, 56))])
def test_small_models_match_the_frozen_reference(config, size):
    torch.manual_seed(3)
    model = DQNModel(heightmap_size=40, **config)
    h, w = (size, size) if isinstance(size, int) else size
    g = torch.Generator().manual_seed(5)
    state = torch.rand(5, h, w, generator=g)
    q_push, q_grasp = model.q_maps(state)
    ref_push, ref_grasp = reference_q_maps(model, state)
    assert float(np.abs(q_push - ref_push).max()) < 1e-5
    assert float(np.abs(q_grasp - ref_grasp).max()) < 1e-5
