"""The Target Similarity Network: a ResNet encoder f_phi over segment crops and a relation module f_varphi.

f_phi maps a crop (RGB or RGB-D, optionally with the background removed)
to a unit-length embedding; f_varphi, two fully connected layers over the
concatenated reference and segment features, gives the similarity logit.
Checkpoints are Hugging Face style folders (config.json + model.safetensors).
"""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path

import numpy as np
import torch
from huggingface_hub import PyTorchModelHubMixin
from torch import nn
from torch.nn import functional as F

from iosg_cli.models.tsn.configuration_tsn import TSNConfig


class BasicBlock(nn.Module):
    expansion = 1

    def __init__(self, cin: int, cout: int, stride: int):
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cout, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(cout)
        self.conv2 = nn.Conv2d(cout, cout, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(cout)
        self.down = None
        if stride != 1 or cin != cout:
            self.down = nn.Sequential(nn.Conv2d(cin, cout, 1, stride, bias=False), nn.BatchNorm2d(cout))

    def forward(self, x):
        out = F.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        return F.relu(out + (x if self.down is None else self.down(x)))


class Bottleneck(nn.Module):
    expansion = 4

    def __init__(self, cin: int, cout: int, stride: int):
        super().__init__()
        mid = cout // 4
        self.conv1 = nn.Conv2d(cin, mid, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(mid)
        self.conv2 = nn.Conv2d(mid, mid, 3, stride, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(mid)
        self.conv3 = nn.Conv2d(mid, cout, 1, bias=False)
        self.bn3 = nn.BatchNorm2d(cout)
        self.down = None
        if stride != 1 or cin != cout:
            self.down = nn.Sequential(nn.Conv2d(cin, cout, 1, stride, bias=False), nn.BatchNorm2d(cout))

    def forward(self, x):
        out = F.relu(self.bn1(self.conv1(x)))
        out = F.relu(self.bn2(self.conv2(out)))
        out = self.bn3(self.conv3(out))
        return F.relu(out + (x if self.down is None else self.down(x)))


class ResNetEncoder(nn.Module):
    """ResNet-18 / ResNet-50 layout for small crops: 3x3 stem, four stages, global pooling, projection."""

    def __init__(self, in_channels: int, arch: str, width: int, embed_dim: int):
        super().__init__()
        block, depths, mult = (BasicBlock, (2, 2, 2, 2), 1) if arch == "resnet18" else (Bottleneck, (3, 4, 6, 3), 4)
        self.stem = nn.Sequential(nn.Conv2d(in_channels, width, 3, 2, 1, bias=False), nn.BatchNorm2d(width), nn.ReLU())
        layers, cin = [], width
        for stage, depth in enumerate(depths):
            cout = width * (2 ** stage) * mult
            for k in range(depth):
                layers.append(block(cin, cout, 2 if (k == 0 and stage > 0) else 1))
                cin = cout
        self.stages = nn.Sequential(*layers)
        self.proj = nn.Linear(cin, embed_dim)

    def forward(self, x):
        x = self.stages(self.stem(x))
        return F.normalize(self.proj(torch.flatten(F.adaptive_avg_pool2d(x, 1), 1)), dim=1)


class TSN(nn.Module, PyTorchModelHubMixin, library_name="iosg", tags=["iosg", "tsn", "one-shot-matching"]):
    """Target Similarity Network; keyword arguments are the fields of ``TSNConfig``."""

    def __init__(self, **config):
        super().__init__()
        self.config = TSNConfig(**{k: v for k, v in config.items() if k in {f.name for f in fields(TSNConfig)}}).validate()
        c = self.config
        self.encoder = ResNetEncoder(c.in_channels, c.arch, c.width, c.embed_dim)
        self.relation = nn.Sequential(nn.Linear(4 * c.embed_dim, c.relation_hidden), nn.ReLU(),
                                      nn.Linear(c.relation_hidden, 1))

    def embed(self, x: torch.Tensor) -> torch.Tensor:
        return self.encoder(x)

    def relate(self, ref: torch.Tensor, seg: torch.Tensor) -> torch.Tensor:
        """Logits for pairs of embeddings (broadcast over leading dimensions)."""
        ref, seg = torch.broadcast_tensors(ref, seg)
        if self.config.loss == "triplet":
            return (ref * seg).sum(-1) * 10.0
        return self.relation(torch.cat([ref, seg, ref * seg, (ref - seg).abs()], dim=-1)).squeeze(-1)

    def forward(self, ref: torch.Tensor, seg: torch.Tensor) -> torch.Tensor:
        return self.relate(self.embed(ref), self.embed(seg))

    def reference_embeddings(self, x: torch.Tensor) -> torch.Tensor:
        """(V, N, D): embeddings of reference crops turned by 0/90/180/270 degrees (and mirrored when V = 8).

        A reference shows the target in another pose; scoring it in several
        orientations and averaging makes the match less sensitive to that pose.
        """
        views = [torch.rot90(x, k, dims=(2, 3)) for k in range(4)]
        views += [torch.flip(v, dims=(3,)) for v in views]
        views = views[: self.config.reference_views]
        return self.embed(torch.cat(views)).reshape(len(views), x.shape[0], -1)

    def score_embeddings(self, ref_views: torch.Tensor, seg: torch.Tensor) -> torch.Tensor:
        """Probabilities (M,) for one reference's view embeddings (V, D) against segment embeddings (M, D)."""
        return torch.sigmoid(self.relate(ref_views[:, None, :], seg[None, :, :])).mean(dim=0)

    def crops_tensor(self, crops) -> torch.Tensor:
        return torch.from_numpy(np.stack([c.channels(self.config.input_mode) for c in crops]))

    @torch.no_grad()
    def embed_reference(self, reference) -> torch.Tensor:
        """(V, D) view embeddings of one reference crop (compute once per target, reuse every step)."""
        self.eval()
        return self.reference_embeddings(self.crops_tensor([reference]))[:, 0]

    @torch.no_grad()
    def score_crops(self, reference, crops, reference_embedding: torch.Tensor | None = None) -> np.ndarray:
        """Probability that each crop shows the reference's object."""
        if not crops:
            return np.zeros(0, np.float32)
        self.eval()
        ref_views = self.embed_reference(reference) if reference_embedding is None else reference_embedding
        return self.score_embeddings(ref_views, self.embed(self.crops_tensor(crops))).numpy().astype(np.float32)


def save_tsn(model: TSN, folder: str | Path) -> Path:
    """config.json (with its type tag) + model.safetensors."""
    folder = Path(folder)
    model.save_pretrained(folder, config=model.config.to_dict())
    return folder


def load_tsn(path: str | Path | None = None) -> TSN:
    """Load a TSN checkpoint folder, refusing anything but a valid config.json + safetensors pair."""
    from iosg_cli.models.checkpoint import load_checkpoint

    if path is None:
        from iosg_cli.models.checkpoint import default_model

        path = default_model("tsn")
    return load_checkpoint(path, "tsn", TSN)
