"""run-real and calibrate on the safety issues of a real arm: SIGTERM and SIGHUP mid-motion, a workspace the camera
cannot see, non-finite replies, and damaged or mismatched replays; each gets one clear message and a readable
record."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time

import pytest
import yaml

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from support.cli import iosg, strict_loads  # noqa: E402
from support.tcp_controller import Controller  # noqa: E402

SCENE = "coordination-02"
FAST = ("--policy", "random", "--similarity", "color-hist")      # no model to load: the first motion comes soon


def strict_steps(record):
    return [strict_loads(line) for line in (record / "steps.jsonl").read_text().splitlines()]


def sim_args(*extra):
    return ("--camera", "sim", "--camera-opt", f"scene={SCENE}", *extra)


def _default_stop_signals():
    """A child as a terminal starts it: a suite run under nohup would hand it an ignored SIGHUP, which run-real
    rightly keeps ignoring."""
    for signum in (signal.SIGTERM, signal.SIGHUP, signal.SIGINT):
        signal.signal(signum, signal.SIG_DFL)


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP])
def test_a_stop_signal_mid_motion_stops_the_robot_like_ctrl_c(tmp_path, signum):
    record = tmp_path / "rec"
    with Controller("slow", delay=60) as controller:
        proc = subprocess.Popen([sys.executable, "-m", "iosg_cli", "run-real", *sim_args(*FAST), "--robot",
                                 "tcp-json", "--robot-opt", f"port={controller.port}", "--record", str(record)],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                preexec_fn=_default_stop_signals)
        try:
            deadline = time.monotonic() + 120
            while not controller.commands_seen and time.monotonic() < deadline and proc.poll() is None:
                time.sleep(0.05)
            assert controller.commands_seen, proc.communicate()[1] if proc.poll() is not None else "no command"
            sent = time.monotonic()
            proc.send_signal(signum)
            _, err = proc.communicate(timeout=30)
            took = time.monotonic() - sent
        finally:
            if proc.poll() is None:
                proc.kill()
        stops = controller.wait_for("stop")
        halted = controller.halted
    assert proc.returncode == 128 + signum, err
    assert f"interrupted by {signal.Signals(signum).name}" in err
    assert "Traceback" not in err and took < 10                  # it did not wait for the 60 s motion
    assert stops and halted == 1                                  # the stop reached the controller mid-motion
    status = strict_loads((record / "run.json").read_text())
    assert status["status"] == "interrupted" and signal.Signals(signum).name in status["message"]
    assert status["last_command"]["kind"] in ("push", "grasp") and strict_steps(record) == []


def _calibration_file(tmp_path, change):
    from iosg_cli.real.calibration import dump_calibration, sim_calibration

    data = yaml.safe_load(dump_calibration(sim_calibration()))
    change(data)
    path = tmp_path / "cal.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _far_workspace(data):
    data["workspace"]["x"] = [2.276, 2.724]


def _millimetres(data):
    for row, value in zip(data["camera_to_robot"]["matrix"], (500.0, 0.0, 750.0)):
        row[3] = value


UNSEEN = [(_far_workspace, "workspace", "give workspace x and y in metres"),
          (_millimetres, "camera_to_robot", "translation in metres (0.5, not 500)")]


@pytest.mark.parametrize("change, field, fix", UNSEEN)
def test_run_real_refuses_a_workspace_the_camera_cannot_see_before_any_motion(tmp_path, change, field, fix):
    cal, record, out = _calibration_file(tmp_path, change), tmp_path / "rec", tmp_path / "out.json"
    with Controller("normal") as controller:
        res = iosg("run-real", *sim_args(*FAST), "--calibration", str(cal), "--robot", "tcp-json", "--robot-opt",
                   f"port={controller.port}", "--record", str(record), "--out", str(out))
        motions = [m for m in controller.messages() if isinstance(m, dict) and m.get("type") in ("push", "grasp")]
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert f"{cal}: {field}: only 0 depth points of the frame fall inside the workspace" in res.stderr
    assert fix in res.stderr and "iosg calibrate table" in res.stderr
    assert motions == [] and not out.exists()
    status = strict_loads((record / "run.json").read_text())
    assert status["status"] == "failed" and "does not see it" in status["message"] and strict_steps(record) == []


@pytest.mark.parametrize("change, field, fix", UNSEEN)
def test_calibrate_check_and_table_refuse_a_workspace_the_camera_cannot_see(tmp_path, change, field, fix):
    cal, out = _calibration_file(tmp_path, change), tmp_path / "check.png"
    for command in (("check", "--out", str(out)), ("table", "--out", str(tmp_path / "fitted.yaml"))):
        res = iosg("calibrate", *command, *sim_args(), "--calibration", str(cal))
        assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
        assert f"{cal}: {field}: only 0 depth points" in res.stderr and fix in res.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cal.yaml"]          # nothing written


def _half_seen_workspace(data):
    data["workspace"]["x"] = [0.676, 1.124]          # the sim camera sees x up to about 0.77 m on the table


HALF_SEEN = ("the workspace corner x_max,y_min (x 1.124, y -0.224 m, on the table at z 0 m) projects to pixel "
             "(u 387.2, v -232.0), 231.5 px above the top edge of the 480 x 360 image")


def _assert_half_seen(res, cal):
    assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
    assert f"{cal}: workspace: {HALF_SEEN}" in res.stderr
    assert "the image's edge meets the table near x 0.773, y -0.224 m" in res.stderr
    assert "shrink workspace x and y (metres, robot frame) to what the camera sees, or move the camera" in res.stderr
    assert "metres, not millimetres" in res.stderr


def test_run_real_refuses_a_workspace_only_partly_in_view_before_any_motion(tmp_path):
    cal, record, out = _calibration_file(tmp_path, _half_seen_workspace), tmp_path / "rec", tmp_path / "out.json"
    with Controller("normal") as controller:
        res = iosg("run-real", *sim_args(*FAST), "--calibration", str(cal), "--robot", "tcp-json", "--robot-opt",
                   f"port={controller.port}", "--record", str(record), "--out", str(out))
        motions = [m for m in controller.messages() if isinstance(m, dict) and m.get("type") in ("push", "grasp")]
    _assert_half_seen(res, cal)
    assert motions == [] and not out.exists()
    status = strict_loads((record / "run.json").read_text())
    assert status["status"] == "failed" and HALF_SEEN in status["message"] and strict_steps(record) == []


def test_calibrate_check_and_table_refuse_a_workspace_only_partly_in_view(tmp_path):
    cal, out = _calibration_file(tmp_path, _half_seen_workspace), tmp_path / "check.png"
    for command in (("check", "--out", str(out)), ("table", "--out", str(tmp_path / "fitted.yaml"))):
        _assert_half_seen(iosg("calibrate", *command, *sim_args(), "--calibration", str(cal)), cal)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cal.yaml"]          # nothing written


def test_calibrate_check_refuses_corners_off_the_file_intrinsics_before_opening_the_camera(tmp_path):
    def change(data):
        _half_seen_workspace(data)
        data["camera"]["intrinsics"] = {"width": 480, "height": 360, "fx": 494.5459, "fy": 494.5459, "cx": 239.5,
                                        "cy": 179.5}

    cal = _calibration_file(tmp_path, change)
    res = iosg("calibrate", "check", "--camera", "replay", "--camera-opt", f"path={tmp_path / 'no-record'}",
               "--calibration", str(cal), "--out", str(tmp_path / "check.png"))
    _assert_half_seen(res, cal)
    assert "no camera.json" not in res.stderr                   # refused before the camera was opened
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cal.yaml"]


def test_run_real_refuses_a_non_finite_reply_and_writes_strict_json(tmp_path):
    record = tmp_path / "rec"
    with Controller("normal", extra={"detail": {"pose": [0.5, float("nan"), 0.1]}}) as controller:
        res = iosg("run-real", *sim_args(*FAST), "--robot", "tcp-json", "--robot-opt", f"port={controller.port}",
                   "--record", str(record), "--out", str(tmp_path / "out.json"))
        stops = controller.wait_for("stop")
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "the number NaN is not finite" in res.stderr and "fix:" in res.stderr and stops
    status = strict_loads((record / "run.json").read_text())
    assert status["status"] == "failed" and "not finite" in status["message"] and strict_steps(record) == []
    assert not (tmp_path / "out.json").exists()


@pytest.fixture(scope="module")
def dry_record(tmp_path_factory):
    """A two-motion record of the random policy (nothing is ever held: the motion limit ends it)."""
    record = tmp_path_factory.mktemp("dry") / "rec"
    res = iosg("run-real", *sim_args(*FAST), "--robot", "dry-run", "--robot-opt", "answers=n,n", "--max-motions", "2",
               "--record", str(record))
    assert res.returncode == 0, res.stderr
    assert len(strict_steps(record)) == 2
    return record


def replay(record, *extra, reference=None):
    return iosg("run-real", "--reference", str(reference or record / "reference.npz"), "--camera", "replay",
                "--camera-opt", f"path={record}", "--robot", "dry-run", "--robot-opt", f"answers={record}", *FAST,
                *extra)


def test_a_replay_without_the_recorded_motion_limit_names_the_flag(dry_record, tmp_path):
    assert replay(dry_record, "--max-motions", "2").returncode == 0
    res = replay(dry_record)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "the recorded replies ran out at" in res.stderr and "replay with --max-motions 2" in res.stderr


def test_a_truncated_reference_in_a_replayed_record_is_one_clear_error(dry_record, tmp_path):
    copy = tmp_path / "rec"
    shutil.copytree(dry_record, copy)
    reference = copy / "reference.npz"
    reference.write_bytes(reference.read_bytes()[:300])
    res = replay(copy, "--max-motions", "2", "--record", str(tmp_path / "new"))
    assert res.returncode == 2 and "Traceback" not in res.stderr and "BadZipFile" not in res.stderr
    assert f"{reference}: cannot read it, it is cut short or damaged" in res.stderr and "fix:" in res.stderr
    assert not (tmp_path / "new").exists()


def test_a_replayed_reply_with_a_non_finite_number_is_refused(dry_record, tmp_path):
    copy = tmp_path / "rec"
    shutil.copytree(dry_record, copy)
    lines = (copy / "steps.jsonl").read_text().splitlines()
    lines[0] = lines[0].replace('"detail":{', '"detail":{"pose":[0.5,NaN,0.1],', 1)   # written by an older iosg
    (copy / "steps.jsonl").write_text("\n".join(lines) + "\n")
    record = tmp_path / "new"
    res = replay(copy, "--max-motions", "2", "--record", str(record))
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "robot dry-run: the reply to" in res.stderr and "not finite at detail.pose[1]" in res.stderr
    status = strict_loads((record / "run.json").read_text())
    assert status["status"] == "failed" and strict_steps(record) == []


def _camera_height_typo(data):
    data["camera_to_robot"]["matrix"][2][3] = 7.5              # 0.75 m written as 7.5


def _table_far_below(data):
    data["table_height"] = -1.0


@pytest.mark.parametrize("change, around", [(_camera_height_typo, "around z 6.75 m"),
                                            (_table_far_below, "around z 0 m")])
def test_run_real_refuses_a_calibration_whose_heights_leave_the_heightmaps_empty(tmp_path, change, around):
    cal, record, out = _calibration_file(tmp_path, change), tmp_path / "rec", tmp_path / "out.json"
    with Controller("normal") as controller:
        res = iosg("run-real", *sim_args(*FAST), "--calibration", str(cal), "--robot", "tcp-json", "--robot-opt",
                   f"port={controller.port}", "--record", str(record), "--out", str(out))
        motions = [m for m in controller.messages() if isinstance(m, dict) and m.get("type") in ("push", "grasp")]
    assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
    assert f"{cal}: table_height: only 0 of the" in res.stderr and "lie within its heights" in res.stderr
    assert around in res.stderr and "so the heightmaps would be empty" in res.stderr
    assert "iosg calibrate table" in res.stderr and "camera_to_robot translation" in res.stderr
    assert motions == [] and not out.exists()
    status = strict_loads((record / "run.json").read_text())
    assert status["status"] == "failed" and "heightmaps would be empty" in status["message"]
    assert strict_steps(record) == []


def test_a_stop_signal_before_the_robot_answers_says_nothing_moved(tmp_path):
    import socket

    record = tmp_path / "rec"
    with socket.socket() as listener:                            # a controller that never answers the hello
        listener.bind(("127.0.0.1", 0))
        listener.listen(1)
        proc = subprocess.Popen([sys.executable, "-m", "iosg_cli", "run-real", *sim_args(*FAST), "--robot",
                                 "tcp-json", "--robot-opt", f"port={listener.getsockname()[1]}", "--robot-opt",
                                 "connect_timeout=60", "--record", str(record)],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                preexec_fn=_default_stop_signals)
        try:
            listener.settimeout(120)
            conn, _ = listener.accept()
            with conn:
                conn.settimeout(30)
                assert b"hello" in conn.recv(4096)
                proc.send_signal(signal.SIGTERM)
                _, err = proc.communicate(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
    assert proc.returncode == 143, err
    assert "interrupted by SIGTERM: before the robot tcp-json was connected: nothing moved; no record was " \
           "written" in err
    assert "told to stop" not in err and "holds the motions" not in err and "Traceback" not in err
    assert not (record / "run.json").exists()


def _reply_of_text(reply):
    return "held"


def _held_as_text(reply):
    return {**reply, "held": "yes"}


def _detail_as_list(reply):
    return {**reply, "detail": [1, 2]}


@pytest.mark.parametrize("damage, words", [(_reply_of_text, 'is not an object: "held"'),
                                           (_held_as_text, 'has no boolean "held"'),
                                           (_detail_as_list, 'has a "detail" that is not an object')])
def test_a_damaged_reply_in_a_replayed_record_is_one_clear_error(dry_record, tmp_path, damage, words):
    copy = tmp_path / "rec"
    shutil.copytree(dry_record, copy)
    steps = strict_steps(copy)
    steps[0]["reply"] = damage(steps[0]["reply"])
    (copy / "steps.jsonl").write_text("".join(json.dumps(s) + "\n" for s in steps))
    res = replay(copy, "--max-motions", "2")
    assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
    assert f"{copy / 'steps.jsonl'}: reply: the recorded reply of motion 0 {words}" in res.stderr
    assert "the record is damaged" in res.stderr and "numbers where numbers are expected" not in res.stderr


def test_a_replay_of_an_interrupted_or_cut_short_record_says_so(dry_record, tmp_path):
    interrupted, cut = tmp_path / "interrupted", tmp_path / "cut"
    for copy in (interrupted, cut):
        shutil.copytree(dry_record, copy)
        lines = (copy / "steps.jsonl").read_text().splitlines()
        (copy / "steps.jsonl").write_text(lines[0] + "\n" + lines[1][:len(lines[1]) // 2])   # motion 1 cut short
    status = strict_loads((interrupted / "run.json").read_text())
    (interrupted / "run.json").write_text(json.dumps({**status, "status": "interrupted",
                                                      "message": "stopped by SIGTERM"}))
    res = replay(interrupted, "--max-motions", "2")
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "the recorded replies ran out at" in res.stderr and "--max-motions 2" not in res.stderr
    assert "the recorded run was interrupted after 1 motion(s)" in res.stderr
    assert "replay with --max-motions 1 to replay those" in res.stderr
    res = replay(cut, "--max-motions", "2")
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "the record holds replies for 1 motion(s) but its run went on" in res.stderr
    assert "its steps.jsonl is cut short; replay with --max-motions 1" in res.stderr
    assert replay(cut, "--max-motions", "1").returncode == 0


def test_a_missing_frame_or_a_misshapen_reference_in_a_replay_is_named(dry_record, tmp_path):
    copy = tmp_path / "rec"
    shutil.copytree(dry_record, copy)
    (copy / "frames" / "000001_rgb.png").unlink()
    res = replay(copy, "--max-motions", "2")
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "frame 1 is missing from the record: no frames/000001_rgb.png" in res.stderr
    assert "the record is damaged" in res.stderr and "decisions differ" not in res.stderr
    import numpy as np

    reference = tmp_path / "reference.npz"
    with np.load(dry_record / "reference.npz") as data:
        np.savez(reference, rgb=data["rgb"], depth=data["depth"][:10], mask=data["mask"])
    res = replay(dry_record, "--max-motions", "2", reference=reference)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert f"{reference}: depth: not a reference view: depth has shape (10, 480), expected (360, 480)" in res.stderr
    res = replay(dry_record, "--max-motions", "2", reference=tmp_path)
    assert res.returncode == 2 and f"{tmp_path}: is a folder, not a reference image" in res.stderr


def test_a_replayed_reference_with_nan_depth_is_refused_before_any_motion(dry_record, tmp_path):
    import numpy as np

    reference = tmp_path / "reference.npz"
    with np.load(dry_record / "reference.npz") as data:
        depth = data["depth"].copy()
        depth[data["mask"]] = np.nan                          # the target's depth, as a sensor might miss it
        depth[0, 0] = np.inf
        np.savez(reference, rgb=data["rgb"], depth=depth, mask=data["mask"])
    record = tmp_path / "new"
    res = replay(dry_record, "--max-motions", "2", "--record", str(record), reference=reference)
    assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
    assert f"{reference}: depth: not a reference view: its depth has " in res.stderr
    assert "NaN or infinite value(s), the first at row 0, column 0" in res.stderr
    assert "missing depth is 0 there, never NaN" in res.stderr and "similarity" not in res.stderr
    assert not record.exists()                                # refused before anything was opened or written


def test_a_replayed_frame_keeps_nan_as_no_reading_but_refuses_a_depth_that_is_not_numbers(dry_record, tmp_path):
    import numpy as np

    copy = tmp_path / "rec"
    shutil.copytree(dry_record, copy)
    frame = copy / "frames" / "000000_depth.npy"
    depth = np.load(frame)
    depth[0, 0], depth[0, 1] = np.nan, np.inf                 # missing readings outside the workspace: repaired
    np.save(frame, depth)
    res = replay(copy, "--max-motions", "2")
    assert res.returncode == 0, res.stderr
    np.save(frame, np.full(depth.shape, "x"))
    res = replay(copy, "--max-motions", "2")
    assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
    assert f"camera replay {copy}: frames/000000_depth.npy holds <U1 values, not depths in metres" in res.stderr
    assert "the record is damaged" in res.stderr


def test_a_driver_reply_of_the_wrong_types_is_refused():
    from iosg_cli.real.calibration import sim_calibration
    from iosg_cli.real.drivers import DriverContext, RobotError, RobotReply
    from iosg_cli.real.env import RealEnv
    from iosg_cli.real.replay import DryRunRobot
    from iosg_cli.real.sim_drivers import SimCamera
    from iosg_cli.types import Action, Primitive

    class TextReplies(DryRunRobot):                              # a driver of one's own, answering in words
        name = "text-replies"

        def __init__(self, context, reply):
            super().__init__(context)
            self.reply = reply

        def execute(self, command):
            self.sent.append(command)
            return self.reply

    cal = sim_calibration()
    for reply, words in ((RobotReply("yes"), "held = 'yes', not true or false"),
                         (RobotReply(True, "target"), "held_target = 'target', not true, false or None"),
                         (RobotReply(False, None, [1]), "detail = [1], not a dict")):
        context = DriverContext(calibration=cal, say=lambda text: None)          # a simulator of its own
        camera = SimCamera(context, scene=SCENE)
        env = RealEnv(camera, TextReplies(context, reply), cal, camera.reference_view())
        try:
            env.reset()
            with pytest.raises(RobotError) as err:
                env.step(Action(Primitive.GRASP, 0, 112, 112))
            assert err.value.source == "robot text-replies" and words in err.value.message
            assert "RobotReply(held=bool" in err.value.fix
        finally:
            env.close()
