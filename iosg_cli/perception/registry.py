"""Registries of segmenters and similarity backends, filled from installed entry points.

Entry-point groups ``iosg.segmenters`` and ``iosg.similarity``: each entry
names a factory (a class or a function) that takes keyword options and
returns a backend. iosg registers its own built-ins the same way in its
pyproject. ``IOSG_DISABLE_PLUGIN_AUTOLOAD=1`` loads only iosg's own entries.

Built-ins are registered first and keep their names, even one that fails to
load (iosg's own entry names are reserved before anything is imported). A
plugin whose name is already taken is reported and skipped (not even
imported); it can still be chosen by its qualified name ``DISTRIBUTION:NAME``
(e.g. ``my-plugin:tsn``), which names any entry, built-in or plugin, unambiguously. A plugin that fails
to import (any exception, ``sys.exit`` included; only KeyboardInterrupt
propagates) is reported with a warning and skipped.
"""

from __future__ import annotations

import os
import re
import threading
import warnings
from dataclasses import dataclass
from importlib import metadata

from iosg_cli.errors import IosgError
from iosg_cli.registry import Registry

GROUPS = {"segmenter": "iosg.segmenters", "similarity": "iosg.similarity"}
OWN_DISTRIBUTION = "iosg"


class PluginWarning(UserWarning):
    """A plugin could not be loaded, or its name was taken."""


def canonical(distribution: str) -> str:
    """A distribution name as pip compares them: lower case, runs of '-', '_', '.' as one '-'."""
    return re.sub(r"[-_.]+", "-", distribution).lower()


@dataclass
class PluginRecord:
    kind: str
    name: str
    value: str
    distribution: str
    loaded: bool
    error: str = ""
    status: str = ""              # loaded | failed | skipped (the name is taken)

    @property
    def qualified(self) -> str:
        return f"{canonical(self.distribution)}:{self.name}"

    @property
    def selected_as(self) -> str:
        """What to pass to --segmenter / --similarity to use this entry."""
        return self.name if self.status == "loaded" else self.qualified if self.status == "skipped" else "-"


METHODS = {"segmenter": "segment", "similarity": "score"}     # what each kind of backend must have


@dataclass
class Backend:
    """A created segmenter or similarity backend and who provides it, to name it in errors."""

    obj: object
    kind: str
    name: str
    origin: str                   # "built-in" or "plugin DISTRIBUTION"

    @property
    def label(self) -> str:
        return f"{self.kind} {self.name!r} ({self.origin})"

    @property
    def fix(self) -> str:
        noun = "similarity backend" if self.kind == "similarity" else self.kind
        other = f"or choose another {noun} (see 'iosg plugins list')"
        if self.origin.startswith("plugin "):
            return f"fix or update the plugin {self.origin[len('plugin '):]} (or uninstall it), {other}"
        return f"check what it was given (the images, the checkpoint it loads), {other}"

    def error(self, problem: str) -> IosgError:
        """One error naming this backend, the problem and the fix."""
        return IosgError(f"{self.label} {problem}", source=f"--{self.kind}", fix=self.fix)

    def call(self, method: str, *args, **kwargs):
        """``obj.method(*args, **kwargs)``; whatever it raises becomes one error naming the backend."""
        try:
            return getattr(self.obj, method)(*args, **kwargs)
        except (IosgError, KeyboardInterrupt):
            raise
        except BaseException as exc:   # a plugin may raise anything, even SystemExit
            raise self.error(f"failed in {method}(): {type(exc).__name__}: {exc}") from None


def _import(ep) -> tuple[object | None, str]:
    """(factory, "") or (None, error text); a plugin may raise anything, even SystemExit, at import."""
    try:
        factory = ep.load()
    except KeyboardInterrupt:
        raise
    except BaseException as exc:  # a broken plugin must not break iosg
        return None, f"{type(exc).__name__}: {exc}"
    if not callable(factory):
        return None, f"{ep.value} is a {type(factory).__name__}, not a class or function"
    return factory, ""


class PluginRegistry(Registry):
    """A registry whose entries come from an entry-point group, loaded on first use."""

    def __init__(self, kind: str, group: str):
        super().__init__(kind)
        self.group = group
        self.records: list[PluginRecord] = []
        self._entries: dict[str, object] = {}        # qualified name -> entry point
        self._qualified: dict[str, object] = {}      # qualified name -> factory, once imported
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
            self._entries.clear()
            self._qualified.clear()
            self.records.clear()
        self._loaded = True
        own_only = os.environ.get("IOSG_DISABLE_PLUGIN_AUTOLOAD", "") not in ("", "0", "false", "no")
        found = []
        for ep in metadata.entry_points(group=self.group):
            dist = ep.dist.name if ep.dist is not None else "?"
            if own_only and dist != OWN_DISTRIBUTION:
                continue
            found.append((dist != OWN_DISTRIBUTION, ep.name, canonical(dist), dist, ep))
        own = {ep.name for plugin, _, _, _, ep in found if not plugin}     # reserved even if one fails to load
        for plugin, _, _, dist, ep in sorted(found, key=lambda f: f[:3]):     # built-ins first
            record = PluginRecord(self.kind, ep.name, ep.value, dist, False)
            self.records.append(record)
            self._entries[record.qualified] = ep
            if plugin and (ep.name in own or ep.name in self._factories):
                owner = self._origins.get(ep.name, "built-in (which failed to load)")
                record.status = "skipped"
                record.error = f"the name is taken by {owner}; select this one as {record.qualified}"
                warnings.warn(f"{self.kind} plugin {ep.name!r} from {dist} skipped: {record.error}",
                              PluginWarning, stacklevel=2)
                continue
            factory, error = _import(ep)
            if factory is None:
                record.status, record.error = "failed", error
                warnings.warn(f"{self.kind} plugin {ep.name!r} ({ep.value}, from {dist}) failed to load: {error}",
                              PluginWarning, stacklevel=2)
                continue
            record.loaded, record.status = True, "loaded"
            self._factories[ep.name] = factory
            self._origins[ep.name] = "built-in" if not plugin else f"plugin {dist}"
            self._qualified[record.qualified] = factory

    def names(self) -> list[str]:
        self.load()
        return super().names()

    def qualified_names(self) -> list[str]:
        self.load()
        return sorted(self._entries)

    def get(self, name: str):
        self.load()
        if ":" in name:
            return self._get_qualified(name)
        failed = [r for r in self.records if r.status == "failed" and r.name not in self._factories]
        exact = [r for r in failed if r.name == name]
        if name not in self._factories and exact:
            raise IosgError(f"{self.kind} {name!r} ({exact[0].value}, from {exact[0].distribution}) failed to "
                            f"load: {exact[0].error}", source=f"--{self.kind}",
                            fix="fix or reinstall what provides it, or choose another backend")
        try:
            return super().get(name)
        except IosgError as exc:
            if not failed:
                raise
            names = ", ".join(sorted({r.name for r in failed}))
            raise IosgError(exc.message, source=exc.source,
                            fix=f"{exc.fix} (failed to load, see 'iosg plugins list': {names})") from None

    def origin_of(self, name: str) -> str:
        """'built-in' or 'plugin DISTRIBUTION' for a name or DISTRIBUTION:NAME that ``get`` accepts."""
        self.load()
        if ":" not in name:
            return self._origins.get(name, "unknown origin")
        dist, _, short = name.partition(":")
        record = next((r for r in self.records if r.qualified == f"{canonical(dist)}:{short}"), None)
        dist = record.distribution if record is not None else dist
        return "built-in" if canonical(dist) == OWN_DISTRIBUTION else f"plugin {dist}"

    def build(self, name: str, **options) -> Backend:
        """Create backend ``name``; a factory that raises, or makes no backend, is named in one error."""
        factory = self.get(name)
        backend = Backend(None, self.kind, name, self.origin_of(name))
        try:
            backend.obj = factory(**options)
        except (IosgError, KeyboardInterrupt):
            raise
        except BaseException as exc:   # a plugin may raise anything, even SystemExit
            raise backend.error(f"could not be created: {type(exc).__name__}: {exc}") from None
        return self._checked(backend)

    def wrap(self, obj) -> Backend:
        """A backend object made elsewhere, named by its registered name when its class is registered."""
        if isinstance(obj, Backend):
            return obj
        self.load()
        name = next((n for n, f in self._factories.items() if f is type(obj)), None)
        if name is None:
            return self._checked(Backend(obj, self.kind, getattr(obj, "name", type(obj).__name__),
                                         f"{type(obj).__module__}.{type(obj).__qualname__}"))
        return self._checked(Backend(obj, self.kind, name, self._origins[name]))

    def _checked(self, backend: Backend) -> Backend:
        method = METHODS.get(self.kind)
        if method and not callable(getattr(backend.obj, method, None)):
            raise backend.error(f"has no {method}() method (its factory returned a {type(backend.obj).__name__})")
        return backend

    def _get_qualified(self, name: str):
        dist, _, short = name.partition(":")
        key = f"{canonical(dist)}:{short}"
        with self._lock:
            if key in self._qualified:
                return self._qualified[key]
            if key not in self._entries:
                raise IosgError(f"no {self.kind} named {name!r} is installed", source=f"--{self.kind}",
                                fix=f"use a name or DISTRIBUTION:NAME from 'iosg plugins list' "
                                    f"({', '.join(sorted(self._entries))})")
            factory, error = _import(self._entries[key])
            if factory is None:
                raise IosgError(f"{self.kind} {name!r} failed to load: {error}", source=f"--{self.kind}",
                                fix="fix or uninstall that plugin, or choose another backend")
            self._qualified[key] = factory
            return factory


SEGMENTERS = PluginRegistry("segmenter", GROUPS["segmenter"])
SIMILARITY = PluginRegistry("similarity", GROUPS["similarity"])


def load_plugins(force: bool = False) -> None:
    SEGMENTERS.load(force)
    SIMILARITY.load(force)


def plugin_report(force: bool = False) -> list[PluginRecord]:
    """Every entry of the four groups: segmenters, similarity backends, camera and robot drivers."""
    from iosg_cli.real.registry import CAMERAS, ROBOTS

    load_plugins(force)
    CAMERAS.load(force)
    ROBOTS.load(force)
    return SEGMENTERS.records + SIMILARITY.records + CAMERAS.records + ROBOTS.records
