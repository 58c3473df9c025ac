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


def flush_denormals() -> None:
    """Treat denormal floats as zero in CPU math (x86 flush-to-zero / denormals-are-zero).

    Trained weights can drive activations into the denormal range, where CPU convolutions get
    several times slower (the shipped DQN: 118 ms a decision instead of 31 ms on 2 cores). Called
    whenever a DQN is built (loaded, or created for training), normally before torch starts its
    worker threads, which inherit the setting; values below 1.2e-38 become 0, which changes no
    result that matters.
    """
    import torch

    torch.set_flush_denormal(True)
