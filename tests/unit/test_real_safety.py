"""Safety of the real-arm path without a simulator: strict JSON out, non-finite replies refused, messages that
name the option, field or flag that fixes them."""

from __future__ import annotations

import json
import os
import socket
import sys
from types import SimpleNamespace

import numpy as np
import pytest
import yaml

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from support.cli import strict_loads  # noqa: E402
from support.tcp_controller import Controller  # noqa: E402

from iosg_cli.errors import IosgError  # noqa: E402
from iosg_cli.fileio import atomic_write_json, json_text  # noqa: E402
from iosg_cli.real.calibration import CalibrationError, load_calibration  # noqa: E402
from iosg_cli.real.drivers import DriverContext, RobotCommand, RobotError  # noqa: E402
from iosg_cli.real.tcp_json import TcpJsonRobot  # noqa: E402


def _grasp(index: int = 0) -> RobotCommand:
    return RobotCommand("grasp", (0.5, 0.0, 0.02), 0.25, (1.0, 0.0), 0.0, 0.01, 0.3, (), index)


NON_FINITE = {"nan": float("nan"), "inf": float("inf"), "minus_inf": -float("inf"), "np32": np.float32("nan"),
              "np64": np.float64("inf"), "array": np.array([1.0, np.nan, np.inf]), "tuple": (0.5, float("nan")),
              "nested": {"pose": [0.1, [float("-inf")]], "ok": 1.5}, "int": np.int64(3), "flag": np.bool_(True)}
EXPECTED = {"nan": None, "inf": None, "minus_inf": None, "np32": None, "np64": None, "array": [1.0, None, None],
            "tuple": [0.5, None], "nested": {"pose": [0.1, [None]], "ok": 1.5}, "int": 3, "flag": True}


@pytest.mark.parametrize("options", [{}, {"compact": True}, {"unknown_as_text": True}])
def test_json_text_never_writes_non_finite_numbers(options):
    text = json_text(NON_FINITE, **options)
    assert "NaN" not in text and "Infinity" not in text
    assert strict_loads(text) == EXPECTED


def test_json_files_are_strict_and_circular_payloads_still_refused(tmp_path):
    path = atomic_write_json(tmp_path / "results.json", {"success_rate": float("nan"), "steps": [NON_FINITE]})
    assert strict_loads(path.read_text()) == {"success_rate": None, "steps": [EXPECTED]}
    loop: list = []
    loop.append(loop)
    with pytest.raises(ValueError, match="Circular"):
        json_text({"loop": loop})
    with pytest.raises(TypeError, match="not JSON serialisable"):
        json_text({"bad": object()})
    shared = [1.0]
    assert strict_loads(json_text({"a": shared, "b": shared})) == {"a": [1.0], "b": [1.0]}   # shared, not circular


def test_non_finite_names_where_the_number_lies():
    from iosg_cli.real.drivers import non_finite

    assert non_finite({"pose": [0.1, float("nan")]}, "detail") == "detail.pose[1]"
    assert non_finite({"w": np.float32("inf")}) == "w"
    assert non_finite({"pose": [0.1, 2], "name": "mug", "held": None}, "detail") is None


@pytest.mark.parametrize("line, number", [
    ('{"id": 1, "ok": true, "held": true, "detail": {"pose": [0.5, NaN, 0.1]}}', "NaN"),
    ('{"id": 1, "ok": true, "held": true, "detail": {"pose": [Infinity, 0, 0]}}', "Infinity"),
    ('{"id": 1, "ok": true, "held": true, "detail": {"width": -Infinity}}', "-Infinity"),
    ('{"id": 1, "ok": true, "held": true, "detail": {"pose": [0.5, 1e999, 0.1]}}', "1e999"),
])
def test_tcp_json_refuses_a_reply_with_a_non_finite_number(line, number):
    with Controller("malformed", garbage=line) as controller:
        robot = TcpJsonRobot(DriverContext(), port=controller.port)
        with pytest.raises(RobotError) as info:
            robot.execute(_grasp())
        stops = controller.wait_for("stop")
    text = str(info.value)
    assert f"malformed reply to grasp #0 (the number {number} is not finite)" in text and "fix:" in text
    assert stops                                                  # told to stop, without waiting for an answer
    with pytest.raises(RobotError, match="was lost"):
        robot.execute(_grasp(1))


def test_tcp_json_hello_timeout_names_connect_timeout():
    with socket.socket() as listener:           # accepts connections (the kernel does) and never answers
        listener.bind(("127.0.0.1", 0))
        listener.listen(1)
        port = listener.getsockname()[1]
        with pytest.raises(RobotError) as info:
            TcpJsonRobot(DriverContext(), port=port, timeout=60, connect_timeout=0.2)
    assert "no reply within 0.2 s to hello" in str(info.value)
    assert "--robot-opt connect_timeout=SECONDS" in info.value.fix and "--robot-opt timeout" not in info.value.fix


def test_tcp_json_command_timeout_names_timeout():
    with Controller("silent") as controller:
        robot = TcpJsonRobot(DriverContext(), port=controller.port, timeout=0.2, connect_timeout=5)
        with pytest.raises(RobotError) as info:
            robot.execute(_grasp())
    assert "no reply within 0.2 s to grasp #0" in str(info.value)
    assert "--robot-opt timeout=SECONDS" in info.value.fix and "connect_timeout" not in info.value.fix


def _calibration(tmp_path, matrix):
    path = tmp_path / "cal.yaml"
    path.write_text(yaml.safe_dump({"camera_to_robot": {"matrix": matrix}}))      # nan, inf: .nan, .inf
    return path


@pytest.mark.parametrize("value, words", [(float("nan"), "row 2, column 3 is nan, not a finite number"),
                                          (float("inf"), "row 2, column 3 is inf, not a finite number"),
                                          ("abc", "row 2, column 3 is 'abc', not a number")])
def test_a_bad_matrix_entry_is_named_by_row_and_column(tmp_path, value, words):
    matrix = [[1, 0, 0, 0.5], [0, 1, value, 0], [0, 0, 1, 0.8], [0, 0, 0, 1]]
    path = _calibration(tmp_path, matrix)
    with pytest.raises(CalibrationError) as info:
        load_calibration(path)
    assert info.value.source == str(path) and info.value.field == "camera_to_robot.matrix"
    assert words in str(info.value) and "rows of 4" not in str(info.value) and "fix:" in str(info.value)


def test_a_calibration_path_that_is_a_folder_says_so(tmp_path):
    with pytest.raises(CalibrationError) as info:
        load_calibration(tmp_path)
    assert info.value.source == str(tmp_path) and "is a folder, not a calibration file" in str(info.value)
    assert "not found" not in str(info.value) and "calibration.yaml" in info.value.fix


def _record(folder, steps: int, max_motions) -> None:
    folder.mkdir()
    (folder / "run.json").write_text(json.dumps({"format": "iosg-run-real-record", "max_motions": max_motions}))
    reply = {"held": False, "held_target": None, "detail": {}}
    (folder / "steps.jsonl").write_text("".join(json.dumps({"index": k, "command": None, "reply": reply}) + "\n"
                                                for k in range(steps)))


@pytest.mark.parametrize("max_motions, words", [(2, "replay with --max-motions 2"), (None, "run.json: policy")])
def test_a_replay_that_outruns_its_record_names_the_recorded_motion_limit(tmp_path, max_motions, words):
    from iosg_cli.real.replay import DryRunRobot

    _record(tmp_path / "rec", 2, max_motions)
    robot = DryRunRobot(DriverContext(say=lambda text: None), answers=str(tmp_path / "rec"))
    robot.execute(_grasp(0))
    robot.execute(_grasp(1))
    with pytest.raises(RobotError) as info:
        robot.execute(_grasp(2))
    assert "the recorded replies ran out at grasp 2" in str(info.value) and words in info.value.fix


@pytest.mark.parametrize("damage", ["truncated", "bit flip"])
def test_a_damaged_reference_npz_is_one_clear_error(tmp_path, damage):
    from iosg_cli.real.record import save_reference
    from iosg_cli.real.run import load_reference

    path = tmp_path / "reference.npz"
    save_reference(path, SimpleNamespace(rgb=np.full((32, 32, 3), 90, np.uint8), depth=np.ones((32, 32), np.float32),
                                         mask=np.ones((32, 32), bool)))
    data = bytearray(path.read_bytes())
    if damage == "truncated":
        data = data[:len(data) // 2]
    else:
        data[200] ^= 0xFF                                   # inside the rgb array's bytes: its CRC fails
    path.write_bytes(bytes(data))
    with pytest.raises(IosgError) as info:
        load_reference(path)
    assert info.value.source == str(path) and "cut short or damaged" in str(info.value) and "reference.npz" in \
        info.value.fix
