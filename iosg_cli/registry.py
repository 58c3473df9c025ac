"""Named registries of components (policies now; segmenters and similarity backends later).

A registry maps a name to a factory. ``get`` on an unknown name raises an
error that lists the names available.
"""

from __future__ import annotations

import difflib
from typing import Callable, Generic, TypeVar

from iosg_cli.errors import IosgError

T = TypeVar("T")


class Registry(Generic[T]):
    def __init__(self, kind: str):
        self.kind = kind
        self._factories: dict[str, Callable[..., T]] = {}
        self._origins: dict[str, str] = {}

    def register(self, name: str, origin: str = "built-in"):
        def deco(factory: Callable[..., T]) -> Callable[..., T]:
            if name in self._factories:
                raise ValueError(f"{self.kind} {name!r} is already registered")
            self._factories[name] = factory
            self._origins[name] = origin
            return factory
        return deco

    def names(self) -> list[str]:
        return sorted(self._factories)

    def origin(self, name: str) -> str:
        return self._origins[name]

    def get(self, name: str) -> Callable[..., T]:
        if name not in self._factories:
            close = difflib.get_close_matches(name, self.names(), n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise IosgError(f"unknown {self.kind} {name!r}{hint}", source=f"--{self.kind}",
                            fix=f"use one of: {', '.join(self.names())}")
        return self._factories[name]

    def create(self, name: str, **kwargs) -> T:
        return self.get(name)(**kwargs)
