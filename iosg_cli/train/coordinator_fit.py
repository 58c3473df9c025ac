"""Fitting the coordinators during ``iosg train-dqn``: IOSG's f_a and GTI's five-feature classifier.

Both learn by binary cross-entropy from recorded grasps (five features, the depth crop m_t, whether
the grasp held the target): the executed grasps and the model's best tried grasps. The feature
normalisation is fixed once, from the grasps recorded when fitting starts.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from iosg_cli.models.bundle import BUNDLE_FOLDERS
from iosg_cli.train.dqn_config import CoordinatorTrainConfig

VARIANTS = ("iosg", "gti")


def set_normalisation(model, mean: np.ndarray, std: np.ndarray) -> None:
    """Feature normalisation of a coordinator (kept in its config.json)."""
    model.config.feature_mean = [float(v) for v in mean]
    model.config.feature_std = [float(v) for v in std]
    model.feature_mean.copy_(torch.as_tensor(model.config.feature_mean))
    model.feature_std.copy_(torch.as_tensor(model.config.feature_std))


class CoordinatorFit:
    """The coordinator models, their optimisers and the grasp samples they learn from."""

    def __init__(self, config: CoordinatorTrainConfig, device: str = "cpu"):
        self.config = config
        self.device = device
        self.models: dict = {}
        self.optimizers: dict = {}
        self.samples = {"features": [], "crops": [], "labels": []}
        self.normalised = False

    @property
    def acting(self):
        """f_a once it has started learning (what the training policy asks for p_c), else None."""
        return self.models.get("iosg") if self.normalised else None

    def ensure(self) -> None:
        from iosg_cli.models.coordinator import CoordinatorModel

        for variant in VARIANTS:
            if variant not in self.models:
                model = CoordinatorModel(variant=variant, tau=self.config.tau).to(self.device)
                self.models[variant] = model
                self.optimizers[variant] = torch.optim.Adam(model.parameters(), lr=self.config.lr)

    def add(self, features: np.ndarray, crop: np.ndarray, label: int) -> None:
        self.samples["features"].append(np.asarray(features, np.float32))
        self.samples["crops"].append(np.asarray(crop).astype(np.float16))
        self.samples["labels"].append(int(label))

    def update(self, rng: np.random.Generator) -> float:
        """A few BCE steps of both coordinators on random recorded grasps (NaN before ``min_samples``)."""
        cfg = self.config
        n = len(self.samples["labels"])
        if n < cfg.min_samples:
            return float("nan")
        self.ensure()
        feats = np.stack(self.samples["features"]).astype(np.float32)
        if not self.normalised:
            mean, std = feats.mean(0), feats.std(0) + 1e-3
            for model in self.models.values():
                set_normalisation(model, mean, std)
            self.normalised = True
        losses = []
        for _ in range(cfg.steps_per_update):
            idx = rng.integers(n, size=min(cfg.batch_size, n))
            f = torch.from_numpy(feats[idx]).to(self.device)
            c = torch.from_numpy(np.stack([self.samples["crops"][k] for k in idx]).astype(np.float32))
            c = c[:, None].to(self.device)
            y = torch.tensor([self.samples["labels"][k] for k in idx], dtype=torch.float32, device=self.device)
            for variant, model in self.models.items():
                model.train()
                logits = model(f, c if variant == "iosg" else None)
                loss = torch.nn.functional.binary_cross_entropy_with_logits(logits, y)
                self.optimizers[variant].zero_grad()
                loss.backward()
                self.optimizers[variant].step()
                model.eval()
                if variant == "iosg":
                    losses.append(float(loss.detach()))
        return float(np.mean(losses))

    # ------------------------------------------------------------ checkpoints
    def save(self, folder: Path) -> None:
        from safetensors.torch import save_file

        from iosg_cli.fileio import atomic_write_json
        from iosg_cli.models.coordinator import save_coordinator
        from iosg_cli.train.checkpoints import optimizer_tensors

        for variant, model in self.models.items():
            save_coordinator(model, folder / BUNDLE_FOLDERS[variant])
            tensors, scalars = optimizer_tensors(self.optimizers[variant])
            save_file(tensors or {"empty": torch.zeros(1)}, str(folder / f"optimizer_{variant}.safetensors"))
            atomic_write_json(folder / f"optimizer_{variant}.json", scalars)

    def restore(self, folder: Path, variants: list, normalised: bool) -> None:
        from iosg_cli.models.checkpoint import load_checkpoint
        from iosg_cli.models.coordinator import CoordinatorModel
        from iosg_cli.train.checkpoints import damaged, read_state, read_tensors, restore_optimizer_state

        for variant in variants:
            if variant not in BUNDLE_FOLDERS:
                raise damaged(folder / "trainer_state.json", f"damaged: it lists an unknown coordinator {variant!r}")
            model = load_checkpoint(folder / BUNDLE_FOLDERS[variant], "iosg-coordinator", CoordinatorModel)
            model = model.to(self.device)
            self.models[variant] = model
            opt = torch.optim.Adam(model.parameters(), lr=self.config.lr)
            tensors = folder / f"optimizer_{variant}.safetensors"
            scalars = folder / f"optimizer_{variant}.json"
            restore_optimizer_state(opt, read_tensors(tensors), read_state(scalars), tensors, scalars)
            self.optimizers[variant] = opt
        self.normalised = bool(normalised)
