"""Options of the fuzz suite: ``--fuzz-examples N`` (or ``IOSG_FUZZ_EXAMPLES=N``) for a longer run."""

from __future__ import annotations

import importlib.util

import pytest

if importlib.util.find_spec("hypothesis") is None:      # the 'test' extra brings it; without it, skip the suite
    collect_ignore_glob = ["test_fuzz_*.py"]


def pytest_addoption(parser):
    parser.addoption("--fuzz-examples", type=int, default=None, metavar="N",
                     help="examples per fuzz property (default 30 in-process, 5 through the CLI; N / 5 there). "
                          "Also IOSG_FUZZ_EXAMPLES=N; IOSG_FUZZ_SEED=S explores other inputs.")


def pytest_configure(config):
    if importlib.util.find_spec("hypothesis") is not None:
        from . import harness

        harness.configure(config.getoption("--fuzz-examples", default=None))


@pytest.fixture(scope="session")
def fuzz_root(tmp_path_factory):
    """A folder for the examples' files (each example works in a fresh folder inside it)."""
    return tmp_path_factory.mktemp("fuzz")


@pytest.fixture(autouse=True)
def _keep_subnormals():
    """Loading a DQN anywhere earlier in the session flushes subnormal floats to zero (process-wide), which
    breaks hypothesis's float strategies: undo it around every fuzz test."""
    from .harness import keep_subnormals

    keep_subnormals()
    yield
    keep_subnormals()
