"""The model zoo: a registry of checkpoints by name, resolved from shipped files, the hub cache or the hub."""

from iosg_cli.zoo.registry import ZooEntry, load_registry  # noqa: F401
from iosg_cli.zoo.resolve import resolve_model  # noqa: F401
