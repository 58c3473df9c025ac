"""Installed test distributions: one module with entry points, laid out as ``pip install --target`` does."""

from __future__ import annotations


def install_fake_plugin(site, dist_name: str, module_code: str, entry_points: str) -> None:
    """Write ``module_code`` as a module of distribution ``dist_name`` into ``site``, with a dist-info whose
    ``entry_points.txt`` is ``entry_points``."""
    module = dist_name.replace("-", "_")
    (site / f"{module}.py").write_text(module_code)
    dist = site / f"{module}-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist_name}\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(entry_points)
