"""Configuration of the push-grasp DQN (stored in the checkpoint's config.json)."""

from __future__ import annotations

from dataclasses import asdict, dataclass

from iosg_cli.models.config_checks import ConfigFieldError, check_choice, check_int, check_int_list
from iosg_cli.types import DEFAULT_NUM_ROTATIONS

TRUNKS = ("fcn", "resnet")
NORMS = ("none", "group")
CONFIG_TYPE = "iosg-dqn"
IN_CHANNELS = 5                          # S, R, G, B, D (build_state)
SIZE_RANGES = {"num_rotations": (1, 128), "heightmap_size": (8, 4096), "width": (4, 512), "rotate_stride": (1, 16)}


@dataclass
class DQNConfig:
    """Architecture of a DQN: a shared encoder over K rotations of s_t = (S, R, G, B, D), two decoders.

    The input is average-pooled by ``rotate_stride`` and rotated onto a square
    canvas large enough to hold every rotation of the heightmap (corners kept);
    the encoder works at 1/2 and 1/4 of that canvas (``fcn``) or down to 1/16
    (``resnet``); each decoder upsamples back to 1/2 of the canvas with
    transposed convolutions and the Q-map is rotated back and sampled at full
    heightmap resolution.

    ``fcn`` (the default) is sized for a CPU decision: no normalisation layers,
    so a batch of K rotations of one state and a training batch of B states
    compute each sample alike. ``resnet`` (basic residual blocks with
    GroupNorm, also batch-independent) is heavier; use it with a GPU, e.g.
    ``trunk="resnet", width=32, rotate_stride=1``.
    """

    type: str = CONFIG_TYPE
    in_channels: int = IN_CHANNELS       # S, R, G, B, D (see build_state)
    num_rotations: int = DEFAULT_NUM_ROTATIONS   # K; rotation r has yaw theta = r * 2 pi / K
    heightmap_size: int = 224            # the size it was built and benchmarked for; forward takes any H x W
    trunk: str = "fcn"                   # fcn (CPU default) or resnet (heavier, for a GPU)
    width: int = 16                      # channels at 1/2 of the canvas; 2x at 1/4 (4x, 8x deeper for resnet)
    rotate_stride: int = 2               # input average-pooled by this before rotating (1 = full resolution)
    dilations: tuple = (1, 2, 4)         # fcn: one residual 3x3 block per entry at 1/4 canvas, with this dilation
    resnet_blocks: tuple = (2, 2, 2)     # resnet: basic blocks per stage (1/4, 1/8, 1/16 of the canvas)
    norm: str = "none"                   # none or group (GroupNorm); resnet always uses group

    def validate(self) -> "DQNConfig":
        """Check every field's type and range (ConfigFieldError names the field)."""
        if self.type != CONFIG_TYPE:
            raise ConfigFieldError("type", f"is {self.type!r}, expected {CONFIG_TYPE!r}", f"set type to {CONFIG_TYPE!r}")
        for field, options in (("trunk", TRUNKS), ("norm", NORMS)):
            check_choice(field, getattr(self, field), options)
        if type(self.in_channels) is not int or self.in_channels != IN_CHANNELS:
            raise ConfigFieldError("in_channels", f"must be {IN_CHANNELS} (S, R, G, B, D), got {self.in_channels!r}",
                                   f"set in_channels to {IN_CHANNELS}")
        for field, (low, high) in SIZE_RANGES.items():
            check_int(field, getattr(self, field), low, high)
        self.dilations = check_int_list("dilations", self.dilations, 1, 64, range(0, 17))
        self.resnet_blocks = check_int_list("resnet_blocks", self.resnet_blocks, 1, 32, range(3, 4))
        return self

    @property
    def canvas_multiple(self) -> int:
        """The rotated canvas side is a multiple of this (the encoder's total stride)."""
        return 4 if self.trunk == "fcn" else 16

    def to_dict(self) -> dict:
        d = asdict(self)
        d["dilations"], d["resnet_blocks"] = list(self.dilations), list(self.resnet_blocks)
        return d
