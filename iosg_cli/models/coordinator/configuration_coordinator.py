"""Configuration of the push-grasp coordinator classifiers (IOSG's f_a and GTI's five-feature MLP)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

from iosg_cli.models.bundle import VARIANTS
from iosg_cli.models.config_checks import ConfigFieldError, check_choice, check_int, check_number, check_number_list

N_FEATURES = 5
SIZE_RANGES = {"crop_size": (9, 255), "feature_width": (1, 4096), "trunk_width": (1, 512), "head_width": (1, 4096)}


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
        """Check every field's type and range (ConfigFieldError names the field)."""
        if self.type != "iosg-coordinator":
            raise ConfigFieldError("type", f"is {self.type!r}, expected 'iosg-coordinator'",
                                   "set type to 'iosg-coordinator'")
        check_choice("variant", self.variant, VARIANTS)
        for name, (low, high) in SIZE_RANGES.items():
            check_int(name, getattr(self, name), low, high)
        self.feature_mean = check_number_list("feature_mean", self.feature_mean, N_FEATURES)
        self.feature_std = check_number_list("feature_std", self.feature_std, N_FEATURES)
        if any(v <= 0 for v in self.feature_std):
            raise ConfigFieldError("feature_std", f"must be positive, got {self.feature_std!r}",
                                   f"set feature_std to {N_FEATURES} positive numbers")
        self.depth_scale = check_number("depth_scale", self.depth_scale, 0.0, 10.0, low_open=True)
        self.tau = check_number("tau", self.tau, 0.0, 1.0)
        return self

    @property
    def uses_crop(self) -> bool:
        return self.variant == "iosg"

    def to_dict(self) -> dict:
        return asdict(self)
