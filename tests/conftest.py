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
