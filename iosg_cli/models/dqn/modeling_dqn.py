"""The push-grasp DQN of IOSG / GTI / VPG: Q-maps for every rotation, pixel and primitive.

The state s_t = (S, R, G, B, D) heightmaps (see :func:`build_state`) is
rotated K times so that the action direction of rotation r (yaw
theta_r = r * 2 pi / K: the push direction, the jaw-closing direction of a
grasp) lies along the canvas' +column axis; a shared encoder and two decoders
(``push_net``, ``grasp_net``) score every canvas pixel; the maps are rotated
back into the heightmap frame. Value ``[r, i, j]`` of a Q-map is the Q of the
action (primitive, r, i, j) whose world pose ``geometry.action_pose`` gives
(row i -> y, column j -> x; direction (cos theta, sin theta) in (x, y) is
(+col, +row) = (cos theta, sin theta) in the heightmap).

Rotations are affine ``grid_sample`` maps about the heightmap centre
((W - 1) / 2, (H - 1) / 2), as ``geometry.rotate_map``; the canvas holds the
whole rotated heightmap, so no corner is lost. Checkpoints are Hugging Face
style folders (config.json with type ``iosg-dqn`` + model.safetensors).
"""

from __future__ import annotations

import math
from dataclasses import fields
from pathlib import Path

import numpy as np
import torch
from huggingface_hub import PyTorchModelHubMixin
from torch import nn
from torch.nn import functional as F

from iosg_cli.models.dqn.configuration_dqn import CONFIG_TYPE, DQNConfig

# fixed input normalisation of build_state (documented there)
COLOR_SCALE = 1.0 / 255.0
DEPTH_UNIT_M = 0.1
DEPTH_MAX_M = 0.4


def build_state(color_hm: np.ndarray, depth_hm: np.ndarray, similarity: np.ndarray) -> torch.Tensor:
    """(5, H, W) float32 network input, channels S, R, G, B, D.

    S: the similarity heightmap clipped to [0, 1]; R, G, B: colour / 255 in
    [0, 1]; D: height above the table in units of 0.1 m, clipped to
    [0, 0.4 m] (so 0 to 4). Missing values (NaN, inf) become 0. Zero in every
    channel is an empty, black table cell: the value rotations pad with.
    """
    color_hm, depth_hm, similarity = np.asarray(color_hm), np.asarray(depth_hm), np.asarray(similarity)
    if color_hm.ndim != 3 or color_hm.shape[2] != 3:
        raise ValueError(f"color heightmap must have shape (H, W, 3), got {color_hm.shape}")
    h, w = color_hm.shape[:2]
    for name, a in (("depth heightmap", depth_hm), ("similarity", similarity)):
        if a.shape != (h, w):
            raise ValueError(f"{name} must have shape {(h, w)} like the colour heightmap, got {a.shape}")
    out = np.empty((5, h, w), np.float32)
    out[0] = np.clip(np.nan_to_num(similarity.astype(np.float32), nan=0.0, posinf=0.0, neginf=0.0), 0.0, 1.0)
    out[1:4] = np.moveaxis(color_hm, 2, 0).astype(np.float32) * COLOR_SCALE
    depth = np.nan_to_num(depth_hm.astype(np.float32), nan=0.0, posinf=0.0, neginf=0.0)
    out[4] = np.clip(depth, 0.0, DEPTH_MAX_M) / DEPTH_UNIT_M
    return torch.from_numpy(out)


# ---------------------------------------------------------------- rotations (pure functions)

def canvas_size(height: int, width: int, stride: int, multiple: int) -> int:
    """Side, in pixels pooled by ``stride``, of a square canvas holding every rotation of an H x W map."""
    diag = math.hypot(height, width) / stride
    return int(math.ceil(diag / multiple - 1e-9)) * multiple


def rotation_thetas(angles: torch.Tensor, height: int, width: int, extent: float) -> tuple[torch.Tensor, torch.Tensor]:
    """``affine_grid`` matrices (N, 2, 3) for yaws ``angles`` (N,): (to canvas, back to the heightmap).

    The canvas spans ``extent`` heightmap pixels on each side, centred on the
    heightmap centre. Canvas point p (centred, in heightmap pixels, (col, row)
    order) shows the heightmap at Rot(theta) p, so the ray from the centre
    along yaw theta lies along the canvas' +column axis. Normalised
    coordinates follow ``align_corners=False``.
    """
    c, s = torch.cos(angles), torch.sin(angles)
    zero = torch.zeros_like(c)
    ex, ey = extent / width, extent / height
    to_canvas = torch.stack([torch.stack([c * ex, -s * ex, zero], -1), torch.stack([s * ey, c * ey, zero], -1)], 1)
    bx, by = width / extent, height / extent
    back = torch.stack([torch.stack([c * bx, s * by, zero], -1), torch.stack([-s * bx, c * by, zero], -1)], 1)
    return to_canvas, back


def rotation_grids(angles: torch.Tensor, height: int, width: int, stride: int, multiple: int):
    """(canvas side, to-canvas grids (N, P, P, 2), back grids (N, H, W, 2)) for ``grid_sample``."""
    canvas = canvas_size(height, width, stride, multiple)
    to_canvas, back = rotation_thetas(angles, height, width, float(canvas * stride))
    n = angles.shape[0]
    return (canvas, F.affine_grid(to_canvas, [n, 1, canvas, canvas], align_corners=False),
            F.affine_grid(back, [n, 1, height, width], align_corners=False))


def rotate_to_canvas(x: torch.Tensor, grid: torch.Tensor) -> torch.Tensor:
    """Sample maps x (N, C, h, w) onto canvases (N, C, P, P) by to-canvas grids (bilinear, zeros outside)."""
    return F.grid_sample(x, grid, mode="bilinear", padding_mode="zeros", align_corners=False)


def canvas_to_heightmap(q: torch.Tensor, grid: torch.Tensor) -> torch.Tensor:
    """Sample canvas maps q (N, C, p, p) back into the heightmap frame by back grids: (N, C, H, W)."""
    return F.grid_sample(q, grid, mode="bilinear", padding_mode="border", align_corners=False)


# ---------------------------------------------------------------- layers

def _norm(kind: str, channels: int) -> nn.Module:
    if kind == "group":
        return nn.GroupNorm(max(1, min(8, channels // 4)), channels)
    return nn.Identity()


class ConvAct(nn.Sequential):
    """3x3 convolution (optionally strided or dilated), normalisation, ReLU."""

    def __init__(self, cin: int, cout: int, stride: int = 1, dilation: int = 1, norm: str = "none"):
        super().__init__(nn.Conv2d(cin, cout, 3, stride, dilation, dilation=dilation, bias=norm == "none"),
                         _norm(norm, cout), nn.ReLU(inplace=True))


class DilatedResidual(nn.Module):
    """relu(x + norm(conv3x3_dilated(x))): context at low cost (fcn trunk)."""

    def __init__(self, channels: int, dilation: int, norm: str):
        super().__init__()
        self.conv = nn.Conv2d(channels, channels, 3, 1, dilation, dilation=dilation, bias=norm == "none")
        self.norm = _norm(norm, channels)

    def forward(self, x):
        return F.relu_(self.norm(self.conv(x)) + x)


class BasicBlock(nn.Module):
    """ResNet basic block with GroupNorm (resnet trunk)."""

    def __init__(self, cin: int, cout: int, stride: int):
        super().__init__()
        self.conv1 = ConvAct(cin, cout, stride, norm="group")
        self.conv2 = nn.Conv2d(cout, cout, 3, 1, 1, bias=False)
        self.norm2 = _norm("group", cout)
        self.down = None
        if stride != 1 or cin != cout:
            self.down = nn.Sequential(nn.Conv2d(cin, cout, 1, stride, bias=False), _norm("group", cout))

    def forward(self, x):
        out = self.norm2(self.conv2(self.conv1(x)))
        return F.relu(out + (x if self.down is None else self.down(x)))


class FCNEncoder(nn.Module):
    """Stem to 1/2, downsampling to 1/4, dilated residual blocks. Features deepest first."""

    def __init__(self, c: DQNConfig):
        super().__init__()
        w = c.width
        self.stem = ConvAct(c.in_channels, w, 2, norm=c.norm)
        self.down = ConvAct(w, 2 * w, 2, norm=c.norm)
        self.blocks = nn.Sequential(*[DilatedResidual(2 * w, d, c.norm) for d in c.dilations])
        self.channels = [2 * w, w]

    def forward(self, x):
        half = self.stem(x)
        return [self.blocks(self.down(half)), half]


class ResNetEncoder(nn.Module):
    """Stem to 1/2, three ResNet stages to 1/4, 1/8, 1/16 (GroupNorm). Features deepest first."""

    def __init__(self, c: DQNConfig):
        super().__init__()
        w = c.width
        self.stem = ConvAct(c.in_channels, w, 2, norm="group")
        stages, cin = [], w
        for k, depth in enumerate(c.resnet_blocks):
            cout = w * 2 ** (k + 1)
            stages.append(nn.Sequential(*[BasicBlock(cin if b == 0 else cout, cout, 2 if b == 0 else 1)
                                          for b in range(depth)]))
            cin = cout
        self.stages = nn.ModuleList(stages)
        self.channels = [8 * w, 4 * w, 2 * w, w]

    def forward(self, x):
        feats = [self.stem(x)]
        for stage in self.stages:
            feats.append(stage(feats[-1]))
        return feats[::-1]


class Decoder(nn.Module):
    """A Q head (PushNet or GraspNet): mixing at the deepest level, then transposed-conv upsampling.

    ``channels`` are the encoder's feature channels, deepest first; each level
    adds the encoder's features of its resolution (an additive skip: cheaper
    than concatenating on a CPU); the output is one Q value per pixel at the
    resolution of the last (shallowest) feature map.
    """

    def __init__(self, channels: list[int], norm: str):
        super().__init__()
        self.mix = ConvAct(channels[0], channels[1], norm=norm)
        self.ups, self.fuse = nn.ModuleList(), nn.ModuleList()
        cur = channels[1]
        for k, skip in enumerate(channels[1:]):
            out = channels[k + 2] if k + 2 < len(channels) else max(4, skip // 2)
            self.ups.append(nn.ConvTranspose2d(cur, skip, 2, 2))
            self.fuse.append(ConvAct(skip, out, norm=norm))
            cur = out
        self.out = nn.Conv2d(cur, 1, 1)

    def forward(self, feats):
        x = self.mix(feats[0])
        for up, fuse, skip in zip(self.ups, self.fuse, feats[1:]):
            x = fuse(F.relu_(up(x)) + skip)
        return self.out(x)


# ---------------------------------------------------------------- the model

class DQNModel(nn.Module, PyTorchModelHubMixin, library_name="iosg", tags=["iosg", "dqn", "push-grasp"]):
    """Push and grasp Q-maps for K rotations; keyword arguments are the fields of ``DQNConfig``."""

    def __init__(self, **config):
        from iosg_cli.models.device import flush_denormals

        super().__init__()
        flush_denormals()              # trained weights make denormal activations: slow CPU math without this
        names = {f.name for f in fields(DQNConfig)}
        self.config = DQNConfig(**{k: v for k, v in config.items() if k in names}).validate()
        c = self.config
        self.encoder = FCNEncoder(c) if c.trunk == "fcn" else ResNetEncoder(c)
        norm = c.norm if c.trunk == "fcn" else "group"
        self.push_net = Decoder(self.encoder.channels, norm)
        self.grasp_net = Decoder(self.encoder.channels, norm)
        self._grids: dict = {}     # (H, W, device, dtype) -> rotation grids, built on first use

    # ------------------------------------------------------------ geometry
    @property
    def device(self) -> torch.device:
        return next(self.parameters()).device

    def geometry(self, height: int, width: int, device, dtype) -> tuple[int, torch.Tensor, torch.Tensor]:
        """(canvas side, to-canvas grids (K, P, P, 2), back grids (K, H, W, 2)) for an H x W heightmap.

        Built once per size, device and dtype and kept on the instance.
        """
        key = (height, width, str(device), dtype)
        if key not in self._grids:
            with torch.inference_mode(False):          # plain tensors, usable later with autograd
                self._grids[key] = self._build_grids(height, width, device, dtype)
        return self._grids[key]

    def _build_grids(self, height: int, width: int, device, dtype):
        c = self.config
        angles = torch.arange(c.num_rotations, dtype=torch.float64) * (2.0 * math.pi / c.num_rotations)
        canvas, to_canvas, back = rotation_grids(angles, height, width, c.rotate_stride, c.canvas_multiple)
        return canvas, to_canvas.to(device=device, dtype=dtype), back.to(device=device, dtype=dtype)

    def _select(self, grids: torch.Tensor, batch: int, rotations: torch.Tensor | None) -> torch.Tensor:
        """Grids of each canvas: all K per state (state-major) or the given rotation per state."""
        k = self.config.num_rotations
        if rotations is None:
            return grids if batch == 1 else grids.repeat(batch, 1, 1, 1)
        rotations = torch.as_tensor(rotations).long().reshape(-1)
        if rotations.shape[0] != batch:
            raise ValueError(f"rotations must have one entry per state ({batch}), got {rotations.shape[0]}")
        if bool((rotations < 0).any()) or bool((rotations >= k).any()):
            raise ValueError(f"rotations must lie in [0, {k}), got {rotations.tolist()}")
        return grids[rotations.to(grids.device)]

    def rotate(self, state: torch.Tensor, rotations: torch.Tensor | None = None) -> torch.Tensor:
        """Pool and rotate states (B, C, H, W) onto canvases: (B * K, C, P, P) state-major, or (B, C, P, P)."""
        b, _, h, w = state.shape
        _, to_canvas, _ = self.geometry(h, w, state.device, state.dtype)
        s = self.config.rotate_stride
        x = state if s == 1 else F.adaptive_avg_pool2d(state, (math.ceil(h / s), math.ceil(w / s)))
        if rotations is None:
            k = self.config.num_rotations
            x = x.expand(k, *x.shape[1:]) if b == 1 else x.repeat_interleave(k, dim=0)
        return rotate_to_canvas(x, self._select(to_canvas, b, rotations))

    def unrotate(self, q: torch.Tensor, height: int, width: int, rotations: torch.Tensor | None = None) -> torch.Tensor:
        """Canvas maps (N, C, p, p) (layout as :meth:`rotate` gives) back to the heightmap: (N, C, H, W)."""
        batch = q.shape[0] // self.config.num_rotations if rotations is None else q.shape[0]
        _, _, back = self.geometry(height, width, q.device, q.dtype)
        return canvas_to_heightmap(q, self._select(back, batch, rotations))

    # ------------------------------------------------------------ network
    def forward(self, state: torch.Tensor, rotations: torch.Tensor | None = None):
        """Q-maps (q_push, q_grasp): each (B, K, H, W), or (B, H, W) at the given rotation per state."""
        if state.ndim != 4 or state.shape[1] != self.config.in_channels:
            raise ValueError(f"state must have shape (B, {self.config.in_channels}, H, W), got {tuple(state.shape)}")
        b, _, h, w = state.shape
        x = self.rotate(state, rotations).contiguous(memory_format=torch.channels_last)
        feats = self.encoder(x)
        q = torch.cat([self.push_net(feats), self.grasp_net(feats)], 1)
        q = self.unrotate(q, h, w, rotations)
        if rotations is None:
            q = q.reshape(b, self.config.num_rotations, 2, h, w)
            return q[:, :, 0], q[:, :, 1]
        return q[:, 0], q[:, 1]

    @torch.no_grad()
    def q_maps(self, state: torch.Tensor, device=None) -> tuple[np.ndarray, np.ndarray]:
        """Numpy Q-maps (push, grasp) for one state (5, H, W) -> (K, H, W) each, or a batch -> (B, K, H, W).

        Runs in eval mode without gradients on ``device`` (default: where the
        model is; the model is moved there if it is elsewhere).
        """
        if device is not None and torch.device(device) != self.device:
            self.to(device)
        state = torch.as_tensor(state)
        single = state.ndim == 3
        was_training = self.training
        self.eval()
        try:
            q_push, q_grasp = self((state[None] if single else state).to(self.device, torch.float32))
        finally:
            self.train(was_training)
        q_push, q_grasp = q_push.float().cpu().numpy(), q_grasp.float().cpu().numpy()
        return (q_push[0], q_grasp[0]) if single else (q_push, q_grasp)

    def num_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())

    def save_pretrained(self, save_directory, *, config=None, **kwargs):
        """config.json (with its type tag) + model.safetensors; the model's own config unless one is given."""
        return super().save_pretrained(save_directory, config=config or self.config.to_dict(), **kwargs)


def save_dqn(model: DQNModel, folder: str | Path) -> Path:
    """Write ``folder``/config.json + model.safetensors."""
    folder = Path(folder)
    model.save_pretrained(folder)
    return folder


def load_dqn(path: str | Path | None = None, device=None) -> DQNModel:
    """Load a DQN from a checkpoint folder, a training run folder or ``zoo:NAME``; refuses anything else."""
    from iosg_cli.models.checkpoint import default_model, load_checkpoint

    model = load_checkpoint(default_model("dqn") if path is None else path, CONFIG_TYPE, DQNModel)
    return model if device is None else model.to(device)
