"""Training the coordinator classifiers (f_a and GTI's five-feature MLP) from recorded grasps.

BCE on the grasp labels, Adam, a stratified split by sample; the feature
normalisation comes from the training part; AUC and Youden's tau (grasp iff
p_c >= tau) are measured on the validation part, and tau is stored in the
model's config. Deterministic for a seed on one machine.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import torch
from torch.nn import functional as F

from iosg_cli.errors import IosgError
from iosg_cli.evaluation.roc import roc_summary
from iosg_cli.models.bundle import VARIANTS
from iosg_cli.models.coordinator import CoordinatorModel


@dataclass
class ClassifierTrainConfig:
    epochs: int = 40
    batch_size: int = 64
    lr: float = 1e-3
    weight_decay: float = 1e-4
    val_fraction: float = 0.2
    augment: bool = True            # m_t turned by 180 degrees or mirrored (the same two-finger grasp)
    seed: int = 0
    threads: int = 2
    model: dict = field(default_factory=dict)     # CoordinatorConfig fields (widths, depth_scale)

    def validate(self) -> "ClassifierTrainConfig":
        if self.epochs < 1 or self.batch_size < 2:
            raise ValueError("epochs must be >= 1 and batch_size >= 2")
        if not 0.0 < self.val_fraction < 1.0:
            raise ValueError(f"val_fraction must lie in (0, 1), got {self.val_fraction}")
        if not (self.lr > 0 and np.isfinite(self.lr)):
            raise ValueError(f"lr must be positive, got {self.lr}")
        return self


def stratified_split(labels: np.ndarray, val_fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(train, validation) sample indices with both labels in both parts, in the same proportion."""
    labels = np.asarray(labels)
    rng = np.random.default_rng(seed)
    train, val = [], []
    for value in (0, 1):
        idx = np.flatnonzero(labels == value)
        if idx.size < 2:
            name = "successful" if value else "failed"
            raise IosgError(f"only {idx.size} {name} grasp(s) recorded; training needs at least 2 of each outcome",
                            source="recorded samples", fix="record more grasps")
        idx = rng.permutation(idx)
        n_val = min(max(1, int(round(val_fraction * idx.size))), idx.size - 1)
        val.append(idx[:n_val])
        train.append(idx[n_val:])
    return np.sort(np.concatenate(train)), np.sort(np.concatenate(val))


def _batch(samples: dict, idx: np.ndarray, uses_crop: bool, flips: np.ndarray | None = None):
    f = torch.from_numpy(samples["features"][idx].astype(np.float32))
    if not uses_crop:
        return f, None
    c = samples["crops"][idx].astype(np.float32)
    if flips is not None:
        mirror, swap = (flips & 1).astype(bool), (flips & 2).astype(bool)
        c[mirror] = c[mirror, ::-1, :]                       # mirror across the closing axis
        c[swap] = c[swap, :, ::-1]                           # swap the two fingers
    return f, torch.from_numpy(np.ascontiguousarray(c))[:, None]


def score_samples(model: CoordinatorModel, samples: dict, source: str | None = None,
                  batch_size: int = 512) -> np.ndarray:
    """p_c of every recorded sample (N,)."""
    size = model.config.crop_size
    if model.config.uses_crop and samples["crops"].shape[1:] != (size, size):
        raise IosgError(f"the data's crops are {samples['crops'].shape[1]} px, the model expects {size} px",
                        source=source, field="crops", fix="use a model trained on crops of this size")
    crops = samples["crops"] if model.config.uses_crop else None
    return np.concatenate([model.predict(samples["features"][k:k + batch_size],
                                         None if crops is None else crops[k:k + batch_size].astype(np.float32))
                           for k in range(0, len(samples["labels"]), batch_size)])


def train_coordinator(samples: dict, variant: str, cfg: ClassifierTrainConfig,
                      progress: Callable[[int, dict], None] | None = None) -> tuple[CoordinatorModel, dict]:
    """Train one coordinator; returns the model (tau set to Youden's on validation) and its metrics."""
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {', '.join(VARIANTS)}, got {variant!r}")
    cfg.validate()
    torch.set_num_threads(cfg.threads)
    t0 = time.perf_counter()
    labels = samples["labels"].astype(np.float32)
    train_idx, val_idx = stratified_split(samples["labels"], cfg.val_fraction, cfg.seed)
    feats = samples["features"][train_idx].astype(np.float64)
    std = feats.std(axis=0)
    std = np.where(std > 1e-6, std, 1.0)
    torch.manual_seed(cfg.seed)
    model = CoordinatorModel(**{**cfg.model, "variant": variant, "crop_size": int(samples["crops"].shape[1]),
                                "feature_mean": feats.mean(axis=0).tolist(), "feature_std": std.tolist()})
    uses_crop = model.config.uses_crop
    optimizer = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    rng = np.random.default_rng(cfg.seed + 1)
    y_val = samples["labels"][val_idx]
    val_samples = {k: samples[k][val_idx] for k in ("features", "crops", "labels")}
    history = []
    for epoch in range(1, cfg.epochs + 1):
        model.train()
        order = rng.permutation(train_idx)
        losses = []
        for start in range(0, order.size, cfg.batch_size):
            idx = order[start:start + cfg.batch_size]
            if idx.size < 2:                 # batch norm needs two samples
                continue
            flips = rng.integers(0, 4, idx.size) if (cfg.augment and uses_crop) else None
            f, c = _batch(samples, idx, uses_crop, flips)
            loss = F.binary_cross_entropy_with_logits(model(f, c), torch.from_numpy(labels[idx]))
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            losses.append(loss.item())
        scores = score_samples(model, val_samples)
        if not np.isfinite(scores).all() or not np.isfinite(losses).all():
            raise IosgError(f"training the {variant} coordinator diverged at epoch {epoch} (NaN loss or "
                            f"confidences)", source="train-classifiers", fix="lower the learning rate (--lr)")
        val_loss = float(F.binary_cross_entropy(torch.from_numpy(scores.astype(np.float64)).clamp(1e-7, 1 - 1e-7),
                                                torch.from_numpy(y_val.astype(np.float64))))
        epoch_roc = roc_summary(scores, y_val, source=f"{variant} coordinator validation")
        record = {"epoch": epoch, "loss": float(np.mean(losses)) if losses else float("nan"), "val_loss": val_loss,
                  "val_auc": epoch_roc["auc"], "val_accuracy_at_tau": epoch_roc["accuracy_at_tau"]}
        history.append(record)
        if progress:
            progress(epoch, record)
    summary = roc_summary(scores, y_val, tau=0.5, source=f"{variant} coordinator validation")
    model.config.tau = summary["tau"]
    metrics = {"variant": variant, "train_samples": int(train_idx.size), "val_samples": int(val_idx.size),
               "train_successes": int(samples["labels"][train_idx].sum()), "val_successes": int(y_val.sum()),
               "val_auc": summary["auc"], "tau": summary["tau"], "youden_j": summary["youden_j"],
               "val_accuracy_at_tau": summary["accuracy_at_tau"], "val_tpr_at_tau": summary["tpr_at_tau"],
               "val_fpr_at_tau": summary["fpr_at_tau"], "val_accuracy_at_0.5": summary["accuracy_at_model_tau"],
               "val_loss": history[-1]["val_loss"], "train_loss": history[-1]["loss"],
               "parameters": sum(p.numel() for p in model.parameters()), "epochs": cfg.epochs,
               "seconds": time.perf_counter() - t0, "history": history}
    metrics["val_scores"], metrics["val_labels"] = scores, y_val     # arrays: written beside, not in the JSON
    return model, metrics


def fit_both(samples: dict, cfg: ClassifierTrainConfig,
             progress: Callable[[str, int, dict], None] | None = None) -> dict[str, tuple[CoordinatorModel, dict]]:
    """f_a ("iosg") and the five-feature GTI coordinator on the same split."""
    return {v: train_coordinator(samples, v, cfg, None if progress is None else
                                 (lambda epoch, rec, v=v: progress(v, epoch, rec))) for v in VARIANTS}
