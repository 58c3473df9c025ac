"""Configuration of the push-grasp coordinator classifiers (IOSG's f_a and GTI's five-feature MLP)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

from iosg_cli.models.bundle import VARIANTS

N_FEATURES = 5


def _unit() -> list[float]:
    return [1.0] * N_FEATURES


def _zero() -> list[float]:
    return [0.0] * N_FEATURES


@dataclass
class CoordinatorConfig:
    """Architecture, input normalisation and decision threshold (stored in config.json).

    ``variant`` "iosg" is f_a (features + depth crop m_t), "gti" the MLP over the five
    features only. ``feature_mean`` / ``feature_std`` normalise (q_g, q_p, r_b, n_b, c_g);
    training sets them from its training part. Grasp iff p_c >= ``tau``.
    """

    type: str = "iosg-coordinator"
    variant: str = "iosg"
    crop_size: int = 61                 # m_t: 2 * 30 + 1 pixels around the best grasp pixel
    feature_width: int = 32             # the two FC layers over the five features
    trunk_width: int = 8                # channels of the first ResNet-18 stage (64 in torchvision)
    head_width: int = 64                # the two FC layers after concatenation
    depth_scale: float = 0.1            # m_t heights (m) are divided by this before the trunk
    feature_mean: list = field(default_factory=_zero)
    feature_std: list = field(default_factory=_unit)
    tau: float = 0.5

    def validate(self) -> "CoordinatorConfig":
        if self.type != "iosg-coordinator":
            raise ValueError(f"config type is {self.type!r}, expected 'iosg-coordinator'")
        if self.variant not in VARIANTS:
            raise ValueError(f"variant must be one of {', '.join(VARIANTS)}, got {self.variant!r}")
        for name in ("crop_size", "feature_width", "trunk_width", "head_width"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        if self.crop_size < 9:
            raise ValueError(f"crop_size must be at least 9, got {self.crop_size}")
        for name in ("feature_mean", "feature_std"):
            values = getattr(self, name)
            if (not isinstance(values, (list, tuple)) or len(values) != N_FEATURES
                    or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values)):
                raise ValueError(f"{name} must be {N_FEATURES} finite numbers, got {values!r}")
        if any(v <= 0 for v in self.feature_std):
            raise ValueError(f"feature_std must be positive, got {self.feature_std!r}")
        if not (isinstance(self.depth_scale, (int, float)) and self.depth_scale > 0):
            raise ValueError(f"depth_scale must be positive, got {self.depth_scale!r}")
        if not (isinstance(self.tau, (int, float)) and math.isfinite(self.tau)):
            raise ValueError(f"tau must be a finite number, got {self.tau!r}")
        self.feature_mean = [float(v) for v in self.feature_mean]
        self.feature_std = [float(v) for v in self.feature_std]
        return self

    @property
    def uses_crop(self) -> bool:
        return self.variant == "iosg"

    def to_dict(self) -> dict:
        return asdict(self)
