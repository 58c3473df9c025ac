"""Choosing where models run: ``--device cpu`` (the default) or ``cuda`` when torch sees a GPU."""

from __future__ import annotations

from iosg_cli.errors import IosgError


def check_device(device: str, option: str = "--device") -> str:
    """``device`` if torch can use it; a clear error otherwise."""
    if device == "cpu":
        return device
    if device == "cuda" or device.startswith("cuda:"):
        import torch

        if not torch.cuda.is_available():
            raise IosgError("torch sees no CUDA device", source=option, fix="use --device cpu")
        return device
    raise IosgError(f"unknown device {device!r}", source=option, fix="use cpu or cuda")
