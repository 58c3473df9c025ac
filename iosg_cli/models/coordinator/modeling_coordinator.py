"""The coordinator classifiers: grasp confidence p_c from the domain features (and the depth crop m_t).

f_a ("iosg"): two FC + BN + ReLU layers over (q_g, q_p, r_b, n_b, c_g), a
ResNet-18-style trunk (BasicBlocks 2-2-2-2, narrow) over m_t, concatenated, two
FC + BN + ReLU layers and a linear output: one logit, p_c = sigmoid(logit).
"gti": the same feature layers and head without the crop trunk.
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

from iosg_cli.models.coordinator.configuration_coordinator import N_FEATURES, CoordinatorConfig
from iosg_cli.models.tsn.modeling_tsn import BasicBlock


def _fc(cin: int, cout: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(cin, cout), nn.BatchNorm1d(cout), nn.ReLU())


class CropTrunk(nn.Module):
    """ResNet-18 layout for one-channel depth crops: 3x3 stride-2 stem, four stages, global average pooling."""

    def __init__(self, width: int):
        super().__init__()
        self.stem = nn.Sequential(nn.Conv2d(1, width, 3, 2, 1, bias=False), nn.BatchNorm2d(width), nn.ReLU())
        layers, cin = [], width
        for stage in range(4):
            cout = width * 2 ** stage
            for k in range(2):
                layers.append(BasicBlock(cin, cout, 2 if (k == 0 and stage > 0) else 1))
                cin = cout
        self.stages = nn.Sequential(*layers)
        self.out_channels = cin

    def forward(self, x):
        return torch.flatten(F.adaptive_avg_pool2d(self.stages(self.stem(x)), 1), 1)


class CoordinatorModel(nn.Module, PyTorchModelHubMixin, library_name="iosg",
                       tags=["iosg", "coordinator", "push-grasp"]):
    """Grasp-confidence classifier; keyword arguments are the fields of ``CoordinatorConfig``."""

    def __init__(self, **config):
        super().__init__()
        names = {f.name for f in fields(CoordinatorConfig)}
        self.config = CoordinatorConfig(**{k: v for k, v in config.items() if k in names}).validate()
        c = self.config
        self.register_buffer("feature_mean", torch.tensor(c.feature_mean, dtype=torch.float32), persistent=False)
        self.register_buffer("feature_std", torch.tensor(c.feature_std, dtype=torch.float32), persistent=False)
        self.features = nn.Sequential(_fc(N_FEATURES, c.feature_width), _fc(c.feature_width, c.feature_width))
        self.trunk = CropTrunk(c.trunk_width) if c.uses_crop else None
        joined = c.feature_width + (self.trunk.out_channels if self.trunk is not None else 0)
        self.head = nn.Sequential(_fc(joined, c.head_width), _fc(c.head_width, c.head_width),
                                  nn.Linear(c.head_width, 1))

    def forward(self, features: torch.Tensor, crops: torch.Tensor | None = None) -> torch.Tensor:
        """Logits (B,) for raw features (B, 5) and depth crops (B, 1, S, S) in metres (None for "gti")."""
        if features.ndim != 2 or features.shape[1] != N_FEATURES:
            raise ValueError(f"features must have shape (B, {N_FEATURES}), got {tuple(features.shape)}")
        x = self.features((features - self.feature_mean) / self.feature_std)
        if self.trunk is not None:
            s = self.config.crop_size
            if crops is None:
                raise ValueError("the 'iosg' coordinator needs the depth crops m_t")
            if crops.ndim != 4 or tuple(crops.shape[1:]) != (1, s, s) or crops.shape[0] != features.shape[0]:
                raise ValueError(f"crops must have shape ({features.shape[0]}, 1, {s}, {s}), "
                                 f"got {tuple(crops.shape)}")
            x = torch.cat([x, self.trunk(crops / self.config.depth_scale)], dim=1)
        return self.head(x).squeeze(1)

    def _tensors(self, features, crops) -> tuple[torch.Tensor, torch.Tensor | None]:
        f = torch.as_tensor(np.asarray(features, dtype=np.float32))
        if f.ndim == 1:
            f = f[None]
        if self.trunk is None:
            return f, None
        if crops is None:
            raise ValueError("the 'iosg' coordinator needs the depth crop m_t")
        m = torch.as_tensor(np.asarray(crops, dtype=np.float32))
        if m.ndim == 2:
            m = m[None]
        return f, m[:, None]

    @torch.no_grad()
    def confidence(self, features: np.ndarray, crop: np.ndarray | None = None) -> float:
        """p_c for one decision: features (5,), crop (S, S) in metres (ignored by "gti")."""
        self.eval()
        f, m = self._tensors(features, crop)
        if f.shape[0] != 1:
            raise ValueError(f"confidence scores one decision: features must have shape ({N_FEATURES},)")
        return float(torch.sigmoid(self(f, m))[0])

    @torch.no_grad()
    def predict(self, features: np.ndarray, crops: np.ndarray | None = None, batch_size: int = 512) -> np.ndarray:
        """p_c (N,) float32 for features (N, 5) and crops (N, S, S)."""
        self.eval()
        f, m = self._tensors(features, crops)
        out = [torch.sigmoid(self(f[k:k + batch_size], None if m is None else m[k:k + batch_size]))
               for k in range(0, f.shape[0], batch_size)]
        return (torch.cat(out) if out else torch.zeros(0)).numpy().astype(np.float32)

    def decide(self, p_c: float) -> bool:
        """Grasp iff p_c >= tau (else push)."""
        return bool(p_c >= self.config.tau)


def save_coordinator(model: CoordinatorModel, folder: str | Path) -> Path:
    """config.json (with its type tag, normalisation and tau) + model.safetensors."""
    folder = Path(folder)
    model.save_pretrained(folder, config=model.config.to_dict())
    return folder


def coordinator_folder(path: str | Path, variant: str | None = None) -> Path:
    """The checkpoint folder ``path`` names: itself when it holds config.json (or is a file), else the
    ``variant`` part (default "iosg": coordinator/) of a bundle: a train-dqn run folder, one of its
    checkpoints/<iteration>/, a train-classifiers output or a zoo bundle such as zoo:coordination-default."""
    from iosg_cli.errors import IosgError
    from iosg_cli.models.bundle import BUNDLE_FOLDERS, check_bundle_parts
    from iosg_cli.models.checkpoint import run_checkpoint
    from iosg_cli.zoo.resolve import resolve_model

    folder = run_checkpoint(Path(resolve_model(path)))
    if folder.is_file() or (folder / "config.json").is_file():
        return folder
    wanted = variant or "iosg"
    part = folder / BUNDLE_FOLDERS.get(wanted, "coordinator")
    if (part / "config.json").is_file():
        check_bundle_parts(folder)
        return part
    if any((folder / name).is_dir() for name in BUNDLE_FOLDERS.values()):
        other = next(v for v in BUNDLE_FOLDERS if v != wanted)
        raise IosgError(f"no {part.name}/config.json in the bundle", source=str(folder),
                        fix=f"train the {wanted} coordinator (iosg train-classifiers writes OUT/{part.name}/), or "
                            f"use the bundle's {other!r} one")
    if (folder / "dqn").is_dir():            # dqn/ alone: a checkpoint from before the coordinators learn
        raise IosgError(f"the bundle holds dqn/ but no coordinator yet (no {part.name}/)", source=str(folder),
                        fix="give a later checkpoint of the run (train-dqn trains the coordinators from stage 2 "
                            "on), or train them with 'iosg train-classifiers --kind coordinator --data RUN --out "
                            "OUT' and give OUT")
    return folder                            # load_checkpoint says what is missing


def load_coordinator(path: str | Path, variant: str | None = None) -> CoordinatorModel:
    """Load a coordinator checkpoint (folder, run folder, bundle or zoo:NAME); ``variant`` picks a bundle's
    part and checks which one it is."""
    from iosg_cli.errors import IosgError
    from iosg_cli.models.checkpoint import load_checkpoint

    model = load_checkpoint(coordinator_folder(path, variant), "iosg-coordinator", CoordinatorModel)
    if variant is not None and model.config.variant != variant:
        raise IosgError(f"the checkpoint is a {model.config.variant!r} coordinator, expected {variant!r}",
                        source=str(path), field="variant", fix=f"pass a {variant} coordinator checkpoint")
    return model
