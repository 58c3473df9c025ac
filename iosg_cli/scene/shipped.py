"""The scenes shipped with iosg (the repository's scenes/ folder, installed with the package)."""

from __future__ import annotations

from pathlib import Path

from iosg_cli.paths import shipped_dir

GROUPS = ("coordination", "exploration", "confusing", "household", "training")
TEST_GROUPS = ("coordination", "exploration", "confusing")


def shipped_root() -> Path:
    """scenes/ of a source checkout, else the copy installed as ``iosg_cli.shipped_scenes``."""
    return shipped_dir("scenes", "shipped_scenes", "coordination")


def shipped_scene_files(group: str | None = None) -> list[Path]:
    root = shipped_root()
    folders = [root / group] if group else [root / g for g in TEST_GROUPS]
    return sorted(p for f in folders if f.is_dir() for p in f.glob("*.yaml"))


def resolve_shipped(name: str) -> list[Path] | None:
    """'coordination', 'exploration/exp-01' or 'all' -> shipped scene files (None if no match)."""
    root = shipped_root()
    if name == "all":
        return shipped_scene_files()
    if (root / name).is_dir():
        return sorted((root / name).glob("*.yaml"))
    for candidate in (root / name, root / f"{name}.yaml"):
        if candidate.is_file():
            return [candidate]
    matches = sorted(root.glob(f"*/{name}.yaml"))
    return matches or None


def scene_files(items: list[str]) -> list[Path]:
    """Scene files for command arguments: paths, folders, globs or shipped names ('all', 'coordination', ...).

    Resolved like ``iosg eval``'s arguments (an existing path wins over a shipped name), without loading them.
    """
    from iosg_cli.scene.loader import find_scene_files

    files: list[Path] = []
    for item in items:
        if not Path(item).exists() and not any(c in item for c in "*?["):
            shipped = resolve_shipped(item)
            if shipped:
                files.extend(shipped)
                continue
        files.extend(find_scene_files([item]))
    seen, unique = set(), []
    for f in files:
        if f.resolve() not in seen:
            seen.add(f.resolve())
            unique.append(f)
    return unique
