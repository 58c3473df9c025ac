"""Type and range checks of config.json values: each failure names its field and the fix."""

from __future__ import annotations

import math


class ConfigFieldError(ValueError):
    """A config value of the wrong type or out of range (a ValueError, so older callers still catch it)."""

    def __init__(self, field: str, problem: str, fix: str):
        self.field, self.problem, self.fix = field, problem, fix
        super().__init__(f"{field} {problem}")


def _is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def check_int(field: str, value, low: int, high: int) -> int:
    """``value`` if it is an integer in [low, high]."""
    if not _is_int(value) or not low <= value <= high:
        raise ConfigFieldError(field, f"must be an integer from {low} to {high}, got {value!r}",
                               f"set {field} to an integer from {low} to {high}")
    return value


def check_number(field: str, value, low: float, high: float, low_open: bool = False) -> float:
    """``value`` as a float if it is a finite number in [low, high] (or (low, high] with ``low_open``)."""
    span = f"{'above' if low_open else 'from'} {low:g} {'and at most' if low_open else 'to'} {high:g}"
    if not _is_number(value) or not ((value > low if low_open else value >= low) and value <= high):
        raise ConfigFieldError(field, f"must be a number {span}, got {value!r}", f"set {field} to a number {span}")
    return float(value)


def check_choice(field: str, value, options) -> str:
    """``value`` if it is one of ``options``."""
    if not isinstance(value, str) or value not in options:
        raise ConfigFieldError(field, f"must be one of {', '.join(map(str, options))}, got {value!r}",
                               f"set {field} to one of {', '.join(map(str, options))}")
    return value


def check_int_list(field: str, value, low: int, high: int, lengths: range) -> tuple:
    """``value`` as a tuple if it is a list of ``lengths`` integers, each in [low, high]."""
    size = (f"{lengths.start}" if len(lengths) == 1 else f"{lengths.start} to {lengths.stop - 1}")
    wanted = f"a list of {size} integers from {low} to {high}"
    if (not isinstance(value, (list, tuple)) or len(value) not in lengths
            or not all(_is_int(v) and low <= v <= high for v in value)):
        raise ConfigFieldError(field, f"must be {wanted}, got {value!r}", f"set {field} to {wanted}")
    return tuple(value)


def check_number_list(field: str, value, length: int, positive: bool = False) -> list[float]:
    """``value`` as a list of floats if it holds ``length`` finite (positive) numbers."""
    wanted = f"a list of {length} finite{' positive' if positive else ''} numbers"
    if (not isinstance(value, (list, tuple)) or len(value) != length
            or not all(_is_number(v) and (v > 0 or not positive) for v in value)):
        raise ConfigFieldError(field, f"must be {wanted}, got {value!r}", f"set {field} to {wanted}")
    return [float(v) for v in value]
