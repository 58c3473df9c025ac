import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session", autouse=True)
def _cache_dir(tmp_path_factory):
    """Mesh / texture caches of the test run live in a temporary folder."""
    os.environ["IOSG_CACHE"] = str(tmp_path_factory.mktemp("iosg-cache"))
    yield


@pytest.fixture
def root() -> Path:
    return ROOT


@pytest.fixture
def mesh_folder(tmp_path):
    """A function writing one watertight block mesh into ``tmp_path/meshes`` and returning that folder."""
    from iosg_cli.sim.shapes import watertight_obj

    def make(name: str, shape: str, size: tuple[float, float, float]) -> Path:
        meshes = tmp_path / "meshes"
        meshes.mkdir(exist_ok=True)
        (meshes / name).write_text(watertight_obj(shape, size))
        return meshes

    return make
