"""Atomic writes and output-path checks shared by every command."""

import os

import pytest

from iosg_cli.errors import IosgError
from iosg_cli.fileio import atomic_write_text, check_output_file, refuse_input_as_output


def test_atomic_writes_get_the_mode_a_plain_open_would(tmp_path):
    old = os.umask(0o022)
    try:
        fresh = atomic_write_text(tmp_path / "fresh.json", "{}")
        assert fresh.stat().st_mode & 0o777 == 0o644
        kept = tmp_path / "kept.json"
        kept.write_text("old")
        kept.chmod(0o640)
        atomic_write_text(kept, "new")
        assert kept.stat().st_mode & 0o777 == 0o640 and kept.read_text() == "new"
    finally:
        os.umask(old)


def test_an_output_equal_to_an_input_or_holding_it_is_refused(tmp_path):
    scene = tmp_path / "scenes" / "s.yaml"
    scene.parent.mkdir()
    scene.write_text("x")
    for out in (scene, tmp_path / "scenes" / ".." / "scenes" / "s.yaml"):
        with pytest.raises(IosgError, match="would replace the input"):
            refuse_input_as_output(out, [scene])
    with pytest.raises(IosgError, match="--out"):
        refuse_input_as_output(tmp_path / "scenes", [scene])        # a folder output holding the input
    refuse_input_as_output(tmp_path / "results.json", [scene, None])  # a different file is fine
    assert scene.read_text() == "x"


def test_unwritable_outputs_are_found_before_any_work(tmp_path):
    with pytest.raises(IosgError, match="cannot write"):
        check_output_file("/proc/iosg-results.json")
    blocker = tmp_path / "a-file"
    blocker.write_text("keep")
    with pytest.raises(IosgError, match="cannot be created"):
        check_output_file(blocker / "sub" / "out.json")
    with pytest.raises(IosgError, match="is a folder"):
        check_output_file(tmp_path)
    assert check_output_file(tmp_path / "new" / "out.json") == tmp_path / "new" / "out.json"
    assert not (tmp_path / "new").exists()                          # the check creates nothing
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a-file"]
