"""One writer per output folder (iosg_cli.run_lock): a second one is refused naming the holder, a killed
holder blocks nothing, and the lock file is never the folder's content."""

import os
import signal
import socket
import sys

import pytest

from iosg_cli.errors import IosgError
from iosg_cli.run_lock import LOCK_FILE, contents, folder_lock, read_holder

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from support.runs import held_lock, tree  # noqa: E402


def test_a_held_folder_is_refused_naming_its_holder_until_the_holder_is_killed(tmp_path):
    run = tmp_path / "run"
    with held_lock(run, "train-tsn") as holder:
        before = tree(run)
        with pytest.raises(IosgError) as info:
            with folder_lock(run, "train-dqn"):
                pass
        text = str(info.value)
        assert f"another process is writing in this folder: pid {holder.pid} on {socket.gethostname()}" in text
        assert "running: python -c" in text and "wait until that train-tsn ends" in text
        assert "give another --run folder" in text and tree(run) == before
        os.kill(holder.pid, signal.SIGKILL)
        holder.wait()
    assert read_holder(run)["pid"] == holder.pid          # the details stay; the OS lock went with the process
    with folder_lock(run, "train-dqn"):
        assert read_holder(run)["pid"] == os.getpid() and read_holder(run)["command"] == "train-dqn"
        with folder_lock(run, "train-dqn"):                # the holder itself may take it again
            (run / "log.csv").write_text("x")
    assert (run / LOCK_FILE).read_text() == ""           # released: no holder


def test_a_run_that_fails_before_writing_leaves_nothing_behind(tmp_path):
    with pytest.raises(RuntimeError):
        with folder_lock(tmp_path / "a" / "run", "train-dqn"):
            raise RuntimeError("refused")
    assert not (tmp_path / "a").exists()
    kept = tmp_path / "kept"
    kept.mkdir()
    with folder_lock(kept, "train-dqn"):
        (kept / "log.csv").write_text("x")
    assert sorted(p.name for p in kept.iterdir()) == [LOCK_FILE, "log.csv"]


def test_the_lock_file_is_not_content_of_the_folder(tmp_path):
    from iosg_cli.data.gendata import GenDataConfig, check_dataset_folder
    from iosg_cli.train.dqn import _run_settings
    from iosg_cli.train.tsn import check_run_folder

    folder = tmp_path / "run"
    folder.mkdir()
    (folder / LOCK_FILE).write_text("")                  # left by a run killed before it wrote anything
    assert contents(folder) == []
    assert _run_settings(folder, None, None, False)[2] is True     # train-dqn: a new run
    check_run_folder(folder)                                       # train-tsn: fine
    check_dataset_folder(folder, GenDataConfig())                  # gen-data: fine
    (folder / "notes.txt").write_text("mine")
    for check in (lambda: _run_settings(folder, None, None, False), lambda: check_run_folder(folder),
                  lambda: check_dataset_folder(folder, GenDataConfig())):
        with pytest.raises(IosgError, match="not made by"):
            check()
