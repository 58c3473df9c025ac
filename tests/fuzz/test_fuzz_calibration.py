"""Malformed calibration files: load_calibration succeeds or raises an IosgError naming the file."""

from __future__ import annotations

import pytest
from hypothesis import given

from iosg_cli.real.calibration import load_calibration

from .harness import expect_clean, fresh_dir, fuzz
from .strategies import calibration_files

pytestmark = pytest.mark.fuzz


@fuzz()
@given(case=calibration_files())
def test_load_calibration_succeeds_or_names_the_file(fuzz_root, case):
    with fresh_dir(fuzz_root) as folder:
        path = case.write(folder)
        expect_clean(lambda: load_calibration(path), [path])
