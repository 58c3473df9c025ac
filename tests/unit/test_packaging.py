"""Every dependency of the package, the extras included, carries an upper bound at a tested version, so a
release made tomorrow cannot break a user's fresh install."""

import re
import tomllib
from pathlib import Path

import pytest

PYPROJECT = Path(__file__).resolve().parents[2] / "pyproject.toml"


def _requirements():
    project = tomllib.loads(PYPROJECT.read_text())["project"]
    yield from (("dependencies", r) for r in project["dependencies"])
    for extra, reqs in project["optional-dependencies"].items():
        yield from ((extra, r) for r in reqs)


@pytest.mark.parametrize("group,requirement", list(_requirements()))
def test_every_requirement_has_an_upper_bound(group, requirement):
    name = re.match(r"[A-Za-z0-9_.\-]+", requirement).group(0)
    specifiers = requirement[len(name):].replace(" ", "").split(",")
    assert any(s.startswith("<") and not s.startswith("<=") for s in specifiers), (
        f"{group}: {requirement!r} has no '<' upper bound")
    assert any(s.startswith(">=") for s in specifiers), f"{group}: {requirement!r} has no lower bound"


def test_fuzz_strategies_use_only_public_hypothesis_api():
    # ConjectureData.draw(label=...) is internal; hypothesis 6.177 removed it and broke the fuzz suite
    text = (PYPROJECT.parent / "tests" / "fuzz" / "strategies.py").read_text()
    assert not re.search(r"draw\([^\n]*label=", text)
    assert "hypothesis.internal" not in text
