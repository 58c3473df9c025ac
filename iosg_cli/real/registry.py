"""Registries of camera and robot drivers, filled from the entry-point groups ``iosg.cameras`` and ``iosg.robots``.

Same mechanism as the perception backends (``iosg_cli.perception.registry``): iosg's own drivers are
registered in its pyproject like any plugin; a third-party distribution adds its own with, e.g.::

    [project.entry-points."iosg.robots"]
    my-arm = "my_package.driver:MyArm"

A factory is called as ``factory(context, **options)`` (``DriverContext``, options from ``--camera-opt`` /
``--robot-opt key=value``).
"""

from __future__ import annotations

from iosg_cli.perception.registry import PluginRegistry

GROUPS = {"camera": "iosg.cameras", "robot": "iosg.robots"}

CAMERAS = PluginRegistry("camera", GROUPS["camera"])
ROBOTS = PluginRegistry("robot", GROUPS["robot"])


def create_driver(registry: PluginRegistry, name: str, context, options: dict):
    """Build a driver, turning a wrong option into a clear error naming the driver and its options."""
    import inspect

    from iosg_cli.errors import IosgError

    factory = registry.get(name)
    try:
        params = inspect.signature(factory).parameters
    except (TypeError, ValueError):
        params = {}
    accepts_any = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())
    known = [p for p in params if p not in ("self", "context")]
    unknown = [k for k in options if params and not accepts_any and k not in known]
    if unknown:
        raise IosgError(f"{registry.kind} {name!r} has no option {unknown[0]!r}", source=f"--{registry.kind}-opt",
                        fix=f"its options are: {', '.join(known) or 'none'}")
    try:
        return factory(context, **options)
    except IosgError:
        raise
    except (TypeError, ValueError) as exc:       # e.g. int("abc") of a port given as text
        given = ", ".join(f"{k}={v!r}" for k, v in options.items()) or "no options"
        raise IosgError(f"{registry.kind} {name!r} could not start with {given}: {type(exc).__name__}: {exc}",
                        source=f"--{registry.kind}-opt", fix="check the option values (numbers where numbers are "
                        "expected)") from exc
