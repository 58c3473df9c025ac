"""Target Similarity Network (TSN)."""

from iosg_cli.models.tsn.configuration_tsn import TSNConfig  # noqa: F401
from iosg_cli.models.tsn.modeling_tsn import TSN, load_tsn, save_tsn  # noqa: F401
