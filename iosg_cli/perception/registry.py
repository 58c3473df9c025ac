"""Registries of segmenters and similarity backends, filled from installed entry points.

Entry-point groups ``iosg.segmenters`` and ``iosg.similarity``: each entry
names a factory (a class or a function) that takes keyword options and
returns a backend. iosg registers its own built-ins the same way in its
pyproject. ``IOSG_DISABLE_PLUGIN_AUTOLOAD=1`` loads only iosg's own entries.
A plugin that fails to import is reported with a warning and skipped.
"""

from __future__ import annotations

import os
import threading
import warnings
from dataclasses import dataclass
from importlib import metadata

from iosg_cli.registry import Registry

GROUPS = {"segmenter": "iosg.segmenters", "similarity": "iosg.similarity"}
OWN_DISTRIBUTION = "iosg"


class PluginWarning(UserWarning):
    """A plugin could not be loaded."""


@dataclass
class PluginRecord:
    kind: str
    name: str
    value: str
    distribution: str
    loaded: bool
    error: str = ""


class PluginRegistry(Registry):
    """A registry whose entries come from an entry-point group, loaded on first use."""

    def __init__(self, kind: str, group: str):
        super().__init__(kind)
        self.group = group
        self.records: list[PluginRecord] = []
        self._loaded = False
        self._lock = threading.Lock()

    def load(self, force: bool = False) -> None:
        with self._lock:
            self._load(force)

    def _load(self, force: bool) -> None:
        if self._loaded and not force:
            return
        if force:
            self._factories.clear()
            self._origins.clear()
            self.records.clear()
        self._loaded = True
        own_only = os.environ.get("IOSG_DISABLE_PLUGIN_AUTOLOAD", "") not in ("", "0", "false", "no")
        for ep in sorted(metadata.entry_points(group=self.group), key=lambda e: e.name):
            dist = ep.dist.name if ep.dist is not None else "?"
            if own_only and dist != OWN_DISTRIBUTION:
                continue
            if ep.name in self._factories:
                self.records.append(PluginRecord(self.kind, ep.name, ep.value, dist, False,
                                                 f"name already taken by {self._origins[ep.name]}"))
                warnings.warn(f"{self.kind} plugin {ep.name!r} from {dist} skipped: the name is already taken "
                              f"by {self._origins[ep.name]}", PluginWarning, stacklevel=2)
                continue
            try:
                factory = ep.load()
            except Exception as exc:  # a broken plugin must not break iosg
                self.records.append(PluginRecord(self.kind, ep.name, ep.value, dist, False,
                                                 f"{type(exc).__name__}: {exc}"))
                warnings.warn(f"{self.kind} plugin {ep.name!r} ({ep.value}, from {dist}) failed to load: "
                              f"{type(exc).__name__}: {exc}", PluginWarning, stacklevel=2)
                continue
            origin = "built-in" if dist == OWN_DISTRIBUTION else f"plugin {dist}"
            self._factories[ep.name] = factory
            self._origins[ep.name] = origin
            self.records.append(PluginRecord(self.kind, ep.name, ep.value, dist, True))

    def names(self) -> list[str]:
        self.load()
        return super().names()

    def get(self, name: str):
        self.load()
        return super().get(name)


SEGMENTERS = PluginRegistry("segmenter", GROUPS["segmenter"])
SIMILARITY = PluginRegistry("similarity", GROUPS["similarity"])


def load_plugins(force: bool = False) -> None:
    SEGMENTERS.load(force)
    SIMILARITY.load(force)


def plugin_report(force: bool = False) -> list[PluginRecord]:
    load_plugins(force)
    return SEGMENTERS.records + SIMILARITY.records
