"""Atomic writes and output-path checks shared by every command."""

import os

import pytest

from iosg_cli.errors import IosgError
from iosg_cli.fileio import atomic_write_text, check_output_file, current_umask, json_text, refuse_input_as_output


def test_atomic_writes_get_the_mode_a_plain_open_would(tmp_path):
    old = os.umask(0o022)
    try:
        assert current_umask() == 0o022
        os.umask(0o027)
        assert current_umask() == 0o027 and current_umask() == 0o027     # reading it leaves it as it was
        os.umask(0o022)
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


def test_a_name_too_long_for_the_write_is_refused_before_any_work(tmp_path):
    """The atomic write's temporary file is longer than the name: a name that fits but whose temporary file
    does not is found by the check, and so is a name that does not fit at all (no traceback)."""
    for length in (250, 300):
        out = tmp_path / ("r" * (length - 5) + ".json")
        with pytest.raises(IosgError, match="File name too long") as info:
            check_output_file(out)
        assert "shorter file name" in str(info.value.fix)
    assert list(tmp_path.iterdir()) == []


def test_json_text_writes_numpy_and_paths_and_refuses_or_marks_the_rest(tmp_path):
    import json

    import numpy as np

    payload = {"n": np.int64(3), "x": np.float32(0.5), "a": np.arange(2), "p": tmp_path}
    assert json.loads(json_text(payload)) == {"n": 3, "x": 0.5, "a": [0, 1], "p": str(tmp_path)}
    with pytest.raises(TypeError, match="not JSON serialisable: object"):
        json_text({"bad": object(), "n": 1})
    assert json.loads(json_text({"bad": {1, 2}, "n": np.int64(1)}, unknown_as_text=True)) == {"bad": "<set: {1, 2}>",
                                                                                               "n": 1}
