"""Configuration of the Target Similarity Network."""

from __future__ import annotations

from dataclasses import asdict, dataclass

from iosg_cli.models.config_checks import ConfigFieldError, check_choice, check_int

INPUT_MODES = ("crop-rgbd", "rgbd", "rgb")
LOSSES = ("both", "bce", "triplet")
ARCHS = ("resnet18", "resnet50")
SIZE_RANGES = {"width": (1, 512), "embed_dim": (1, 4096), "relation_hidden": (1, 8192), "crop_size": (8, 512)}


@dataclass
class TSNConfig:
    """Architecture and input of a TSN (stored in the checkpoint's config.json)."""

    type: str = "tsn"
    input_mode: str = "crop-rgbd"   # crop-rgbd: background removed by the mask; rgbd / rgb: bounding-box crop
    arch: str = "resnet18"          # resnet18 (BasicBlock 2-2-2-2) or resnet50 (Bottleneck 3-4-6-3)
    width: int = 16                 # channels of the first stage (64 in torchvision's ResNets); 16 keeps CPU scoring fast
    embed_dim: int = 128
    relation_hidden: int = 256
    crop_size: int = 32
    loss: str = "both"              # what it was trained with; 'triplet' models score by cosine similarity
    reference_views: int = 8        # the reference is scored in 1, 4 (rotations) or 8 (and mirrored) orientations

    @property
    def in_channels(self) -> int:
        return 3 if self.input_mode == "rgb" else 4

    def validate(self) -> "TSNConfig":
        """Check every field's type and range (ConfigFieldError names the field)."""
        if self.type != "tsn":
            raise ConfigFieldError("type", f"is {self.type!r}, expected 'tsn'", "set type to 'tsn'")
        for field, options in (("input_mode", INPUT_MODES), ("loss", LOSSES), ("arch", ARCHS)):
            check_choice(field, getattr(self, field), options)
        for field, (low, high) in SIZE_RANGES.items():
            check_int(field, getattr(self, field), low, high)
        if type(self.reference_views) is not int or self.reference_views not in (1, 4, 8):
            raise ConfigFieldError("reference_views", f"must be 1, 4 or 8, got {self.reference_views!r}",
                                   "set reference_views to 1, 4 or 8")
        return self

    def to_dict(self) -> dict:
        return asdict(self)
