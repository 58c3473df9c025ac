"""A policy bundle's layout: dqn/ beside one folder per coordinator (no torch needed to name them)."""

from __future__ import annotations

from pathlib import Path

VARIANTS = ("iosg", "gti")                                            # f_a, GTI's five-feature MLP
BUNDLE_FOLDERS = {"iosg": "coordinator", "gti": "gti-coordinator"}   # their folders beside dqn/
# each part of a bundle -> (the checkpoint type its config.json must hold, the coordinator variant or None)
PART_KINDS = {"dqn": ("iosg-dqn", None), **{folder: ("iosg-coordinator", v) for v, folder in BUNDLE_FOLDERS.items()}}


def check_bundle_parts(folder: str | Path) -> None:
    """Every part of the bundle at ``folder`` that has a config.json holds the type and variant its folder stands
    for (dqn/ the DQN, coordinator/ f_a, gti-coordinator/ GTI's MLP); the first that does not is an IosgError."""
    from iosg_cli.errors import IosgError
    from iosg_cli.models.checkpoint import read_config

    for part, (kind, variant) in PART_KINDS.items():
        config_file = Path(folder) / part / "config.json"
        if not config_file.is_file():
            continue
        config = read_config(config_file)
        found = None if isinstance(config, dict) else f"a config.json that is not an object ({type(config).__name__})"
        config = config if isinstance(config, dict) else {}
        found_kind, found_variant = config.get("type"), config.get("variant")
        if found_kind == kind and (variant is None or found_variant == variant):
            continue
        if found is None:
            found = (f"a {found_kind!r} checkpoint" if found_kind is not None else "a config.json with no type") + \
                (f" of variant {found_variant!r}" if found_variant is not None else
                 " of no variant" if variant is not None and found_kind == kind else "")
        expected = f"a {kind!r} checkpoint" + (f" of variant {variant!r}" if variant is not None else "")
        fix = (f"put the {variant} coordinator in {part}/ (train-classifiers writes it to OUT/{part}/)" if variant
               else f"put the DQN of a train-dqn run in {part}/")
        raise IosgError(f"{part}/ holds {found}, expected {expected}", source=str(config_file),
                        field="type" if found_kind != kind else "variant", fix=f"{fix}, or give another bundle")
