"""iosg run-real and iosg calibrate as users run them, on the sim, replay, dry-run and tcp-json drivers."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time

import cv2
import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from support.tcp_controller import Controller  # noqa: E402

SCENE = "coordination-02"


def iosg(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "iosg_cli", *args], capture_output=True, text=True, cwd=cwd)


def popen(*args):
    # Ctrl-C as a user sends it: SIGINT with its default handling (test workers may run with SIGINT ignored,
    # which a child would inherit)
    return subprocess.Popen([sys.executable, "-m", "iosg_cli", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def steps_of(record):
    return [json.loads(line) for line in (record / "steps.jsonl").read_text().splitlines()]


@pytest.fixture(scope="module")
def sim_run(tmp_path_factory):
    """One run-real on the sim camera and robot, recorded."""
    folder = tmp_path_factory.mktemp("sim-run")
    record, out = folder / "rec", folder / "run.json"
    res = iosg("run-real", "--camera", "sim", "--camera-opt", f"scene={SCENE}", "--robot", "sim",
               "--max-motions", "5", "--record", str(record), "--out", str(out))
    assert res.returncode == 0, res.stderr
    return record, json.loads(out.read_text()), res


def test_sim_run_completes_a_shipped_scene_through_the_hardware_path(sim_run):
    record, report, res = sim_run
    assert report["success"] and report["reason"] == "target grasped" and 1 <= report["motions"] <= 5
    status = json.loads((record / "run.json").read_text())
    assert status["status"] == "finished" and status["outcome"]["motions"] == report["motions"]
    steps = steps_of(record)
    assert len(steps) == report["motions"]
    for k, step in enumerate(steps):
        assert step["index"] == k and step["frame"] == k
        assert step["command"]["kind"] == step["action"]["primitive"] and len(step["command"]["waypoints"]) >= 3
        assert set(step["timings"]) == {"capture_s", "prepare_s", "perceive_s", "decide_s", "execute_s"}
        assert step["timings"]["execute_s"] > 0 and step["timings"]["decide_s"] > 0
    last = steps[-1]
    assert last["action"]["primitive"] == "grasp" and last["reply"]["held"] and last["held_target"]
    frames = sorted((record / "frames").iterdir())
    assert len(frames) == 2 * (report["motions"] + 1)          # every observation, the last one included
    assert len(list(record.glob("step_*.png"))) == report["motions"] + 1
    maps = np.load(record / "maps" / "000000.npz")
    assert maps["depth"].shape == (224, 224) and maps["color"].shape == (224, 224, 3)
    assert maps["similarity"].shape == (224, 224) and maps["similarity"].max() > 0.5      # the target is seen
    for name in ("calibration.yaml", "camera.json", "reference.npz", "reference.png"):
        assert (record / name).is_file(), name
    assert "target grasped" in res.stdout


def test_replay_with_dry_run_reproduces_the_decisions_bit_for_bit(sim_run, tmp_path):
    record, report, _ = sim_run
    out = tmp_path / "replay.json"
    res = iosg("run-real", "--reference", str(record / "reference.npz"), "--camera", "replay", "--camera-opt",
               f"path={record}", "--robot", "dry-run", "--robot-opt", f"answers={record}", "--max-motions", "5",
               "--out", str(out))
    assert res.returncode == 0, res.stderr
    replay = json.loads(out.read_text())
    assert replay["success"] == report["success"] and replay["motions"] == report["motions"]
    for key in ("action", "command", "decision", "depth_repair", "held_target"):
        assert [s[key] for s in replay["steps"]] == [s[key] for s in report["steps"]], key
    assert res.stdout.count("dry-run ") == report["motions"]       # the dry-run robot printed each command


def test_a_damaged_depth_frame_is_refused_and_nothing_is_sent(sim_run, tmp_path):
    record, _, _ = sim_run
    copy = tmp_path / "rec"
    shutil.copytree(record, copy)
    depth_file = copy / "frames" / "000000_depth.npy"
    depth = np.load(depth_file)
    depth[100:220, 150:330] = np.nan                           # a large hole over the workspace
    np.save(depth_file, depth)
    new_record = tmp_path / "new"
    res = iosg("run-real", "--reference", str(copy / "reference.npz"), "--camera", "replay", "--camera-opt",
               f"path={copy}", "--robot", "dry-run", "--robot-opt", "answers=t", "--record", str(new_record))
    assert res.returncode == 2
    assert "camera replay" in res.stderr and "depth" in res.stderr and "fix:" in res.stderr
    assert "dry-run " not in res.stdout
    status = json.loads((new_record / "run.json").read_text())
    assert status["status"] == "failed" and status["fault"] == "driver fault"
    assert (new_record / "steps.jsonl").read_text() == ""


def test_small_depth_holes_are_filled_and_the_run_goes_on(sim_run, tmp_path):
    record, report, _ = sim_run
    copy = tmp_path / "rec"
    shutil.copytree(record, copy)
    depth_file = copy / "frames" / "000000_depth.npy"
    depth = np.load(depth_file)
    depth[200:203, 200:203] = 0.0
    depth[50, 60] = np.nan
    np.save(depth_file, depth)
    out = tmp_path / "run.json"
    res = iosg("run-real", "--reference", str(copy / "reference.npz"), "--camera", "replay", "--camera-opt",
               f"path={copy}", "--robot", "dry-run", "--robot-opt", f"answers={copy}", "--max-motions", "1",
               "--out", str(out))
    assert res.returncode == 0, res.stderr
    step = json.loads(out.read_text())["steps"][0]
    assert step["depth_repair"]["filled_pixels"] == 10 and step["depth_repair"]["holes"] == 2


def _tcp_run(controller, record, *extra):
    return iosg("run-real", "--camera", "sim", "--camera-opt", f"scene={SCENE}", "--robot", "tcp-json",
                "--robot-opt", f"port={controller.port}", "--max-motions", "3", "--record", str(record), *extra)


def test_tcp_json_normal_run_sends_the_recorded_commands(tmp_path):
    record = tmp_path / "rec"
    with Controller("normal", held=[True, True, True]) as controller:
        res = _tcp_run(controller, record)
        received = [m for m in controller.messages() if isinstance(m, dict) and m.get("type") in ("push", "grasp")]
        hello = controller.messages("hello")
    assert res.returncode == 0, res.stderr
    steps = steps_of(record)
    assert hello and hello[0]["protocol"] == "iosg-tcp-json"
    assert len(received) == len(steps) >= 1
    for message, step in zip(received, steps):
        assert {k: v for k, v in message.items() if k not in ("type", "id")} == step["command"]
        if step["action"]["primitive"] == "grasp":                    # the controller cannot tell what it holds
            assert step["reply"]["held_target"] is None and step["held_target_from"].startswith("similarity")


@pytest.mark.parametrize("behaviour, options, words, motions", [
    ("closes", {"close_after": 1}, "closed the connection", 1),
    ("silent", {}, "no reply within 1", 0),
    ("malformed", {}, "malformed reply", 0),
    ("refuses", {}, "outside joint limits", 0),
])
def test_tcp_json_faults_stop_the_run_with_a_message_and_a_readable_record(tmp_path, behaviour, options, words,
                                                                            motions):
    record = tmp_path / "rec"
    with Controller(behaviour, **options) as controller:
        res = _tcp_run(controller, record, "--robot-opt", "timeout=1")
        stops = controller.messages("stop")
    assert res.returncode == 2, res.stdout
    assert words in res.stderr and "tcp-json 127.0.0.1" in res.stderr and "fix:" in res.stderr
    assert "Traceback" not in res.stderr
    status = json.loads((record / "run.json").read_text())
    assert status["status"] == "failed" and words in status["message"]
    assert len(steps_of(record)) == motions
    if behaviour in ("silent", "refuses"):                # still connected: told to stop
        assert stops


def test_refused_connection_is_a_clear_error(tmp_path):
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]                  # bound, not listening: connections are refused
        res = iosg("run-real", "--camera", "sim", "--camera-opt", f"scene={SCENE}", "--robot", "tcp-json",
                   "--robot-opt", f"port={port}", "--record", str(tmp_path / "rec"))
    assert res.returncode == 2 and "cannot connect" in res.stderr and "Traceback" not in res.stderr
    assert not (tmp_path / "rec").exists()         # nothing recorded before the drivers are up


def test_ctrl_c_stops_the_robot_and_leaves_a_readable_record(tmp_path):
    record = tmp_path / "rec"
    with Controller("silent") as controller:
        proc = popen("run-real", "--camera", "sim", "--camera-opt", f"scene={SCENE}", "--robot", "tcp-json",
                     "--robot-opt", f"port={controller.port}", "--record", str(record))
        try:
            deadline = time.monotonic() + 120
            while not controller.commands_seen and time.monotonic() < deadline and proc.poll() is None:
                time.sleep(0.05)
            assert controller.commands_seen, proc.communicate()[1] if proc.poll() is not None else "no command"
            proc.send_signal(signal.SIGINT)
            _, err = proc.communicate(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
        stops = controller.wait_for("stop")
    assert proc.returncode == 130 and "interrupted" in err and "Traceback" not in err
    assert stops
    status = json.loads((record / "run.json").read_text())
    assert status["status"] == "interrupted"
    assert steps_of(record) == []


def test_out_of_workspace_actions_never_reach_the_robot():
    from dataclasses import replace

    from iosg_cli.real.calibration import Limits, sim_calibration
    from iosg_cli.real.drivers import DriverContext, UnsafeAction
    from iosg_cli.real.env import RealEnv
    from iosg_cli.real.replay import DryRunRobot
    from iosg_cli.real.sim_drivers import SimCamera
    from iosg_cli.types import Action, Primitive

    cal = sim_calibration()
    cal = replace(cal, limits=Limits(x=cal.workspace.x, y=cal.workspace.y))
    context = DriverContext(calibration=cal, say=lambda text: None)
    camera, robot = SimCamera(context, scene=SCENE), DryRunRobot(context, answers="n")
    env = RealEnv(camera, robot, cal, camera.reference_view())
    try:
        env.reset()
        with pytest.raises(UnsafeAction, match="limits.x|outside the limits"):
            env.step(Action(Primitive.PUSH, 0, 112, 223))     # 10 cm towards +x from the far edge
        with pytest.raises(UnsafeAction, match="limits.y|outside the limits"):
            env.step(Action(Primitive.PUSH, 12, 3, 100))       # 10 cm towards -y from the near edge
        with pytest.raises(UnsafeAction, match="outside"):
            env.step(Action(Primitive.GRASP, 0, 400, 10))
        assert robot.sent == []
        env.step(Action(Primitive.PUSH, 8, 112, 223))          # the other way is inside: sent
        assert len(robot.sent) == 1
    finally:
        env.close()


def test_the_operator_declining_a_motion_stops_the_run(tmp_path):
    from iosg_cli.real.calibration import sim_calibration
    from iosg_cli.real.drivers import DriverContext, OperatorStop
    from iosg_cli.real.record import RunRecorder
    from iosg_cli.real.replay import DryRunRobot
    from iosg_cli.real.run import RunConfig, run_real
    from iosg_cli.real.sim_drivers import SimCamera

    cal = sim_calibration()
    context = DriverContext(calibration=cal, say=lambda text: None)
    camera, robot = SimCamera(context, scene=SCENE), DryRunRobot(context, answers="t")
    recorder = RunRecorder(tmp_path / "rec", {"policy": "random"})
    asked = []
    with pytest.raises(OperatorStop):
        run_real(camera, robot, cal, camera.reference_view(), RunConfig(policy="random", similarity=None),
                 recorder=recorder, confirm=lambda command: asked.append(command) or False)
    assert len(asked) == 1 and robot.sent == []
    assert json.loads((tmp_path / "rec" / "run.json").read_text())["status"] == "stopped"


@pytest.mark.parametrize("camera, robot, extra", [
    (["--camera", "realsense"], ["--robot", "dry-run"], "realsense"),
    (["--camera", "sim", "--camera-opt", f"scene={SCENE}"], ["--robot", "franka", "--robot-opt", "host=172.16.0.2"],
     "franka"),
    (["--camera", "sim", "--camera-opt", f"scene={SCENE}"], ["--robot", "ur", "--robot-opt", "host=192.168.1.5"],
     "ur"),
])
def test_a_missing_hardware_extra_names_the_pip_install(tmp_path, camera, robot, extra):
    # the hardware libraries made unimportable (whether or not they are installed here)
    stubs = tmp_path / "stubs"
    stubs.mkdir()
    for module in ("pyrealsense2", "franky", "rtde_control", "rtde_receive", "rtde_io"):
        (stubs / f"{module}.py").write_text(f"raise ImportError('No module named {module}')\n")
    cal = tmp_path / "cal.yaml"
    assert iosg("calibrate", "sim", "--out", str(cal)).returncode == 0
    ref = tmp_path / "ref.png"
    cv2.imwrite(str(ref), np.full((40, 40, 3), 200, np.uint8))
    res = subprocess.run([sys.executable, "-m", "iosg_cli", "run-real", "--reference", str(ref), *camera, *robot,
                          "--calibration", str(cal), "--policy", "random"], capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": str(stubs)})
    assert res.returncode == 2 and f"pip install -e '.[{extra}]'" in res.stderr and "Traceback" not in res.stderr


@pytest.mark.parametrize("args, words", [
    (["--robot", "tcpjson"], "did you mean 'tcp-json'"),
    (["--robot", "dry-run", "--robot-opt", "colour=red"], "has no option 'colour'"),
    (["--robot", "dry-run", "--robot-opt", "answers"], "is not key=value"),
    (["--robot", "dry-run", "--policy", "heuristic"], "privileged"),
    (["--robot", "dry-run", "--segmenter", "oracle"], "needs the simulator's ground truth"),
    (["--robot", "dry-run", "--similarity", "oracle"], "needs the simulator's ground truth"),
    (["--robot", "tcp-json", "--robot-opt", "port=abc"], "port='abc' is not a port number"),
    (["--robot", "tcp-json", "--robot-opt", "timeout=-1"], "timeout=-1 is not seconds"),
])
def test_bad_driver_choices_get_one_clear_message(args, words):
    res = iosg("run-real", "--camera", "sim", "--camera-opt", f"scene={SCENE}", *args)
    assert res.returncode == 2 and words in res.stderr and "Traceback" not in res.stderr


def test_a_record_folder_from_an_earlier_run_is_refused(sim_run):
    record, _, _ = sim_run
    res = iosg("run-real", "--camera", "sim", "--camera-opt", f"scene={SCENE}", "--robot", "sim",
               "--record", str(record))
    assert res.returncode == 2 and "not empty" in res.stderr


def test_calibrate_check_draws_the_true_workspace_corners(tmp_path):
    """The drawn corners match the corners projected with pybullet's own view and projection matrices."""
    import pybullet as pb

    from iosg_cli.real.calibration import sim_calibration
    from iosg_cli.real.check import CORNER_COLOR
    from iosg_cli.real.visibility import workspace_corners
    from iosg_cli.sim.camera import CameraSpec

    out = tmp_path / "check.png"
    res = iosg("calibrate", "check", "--camera", "sim", "--camera-opt", f"scene={SCENE}", "--out", str(out))
    assert res.returncode == 0, res.stderr
    report = json.loads(out.with_suffix(".json").read_text())
    spec = CameraSpec()
    view = np.array(pb.computeViewMatrix(spec.eye, spec.target, spec.up)).reshape(4, 4).T
    proj = np.array(pb.computeProjectionMatrixFOV(spec.fov_deg, spec.width / spec.height, spec.near,
                                                  spec.far)).reshape(4, 4).T
    image = cv2.cvtColor(cv2.imread(str(out)), cv2.COLOR_BGR2RGB)
    scale = 280 / spec.height                                    # the camera tile is scaled to 280 px high
    tile = image[:280, :int(round(spec.width * scale))]
    marker = np.all(tile == CORNER_COLOR, axis=-1).astype(np.uint8)
    _, _, stats, centroids = cv2.connectedComponentsWithStats(marker)
    for name, point in workspace_corners(sim_calibration()).items():
        clip = proj @ view @ np.append(point, 1.0)
        ndc = clip[:3] / clip[3]
        true = np.array([(ndc[0] + 1) / 2 * spec.width - 0.5, (1 - ndc[1]) / 2 * spec.height - 0.5])
        drawn = np.array(report["corners_px"][name])
        assert np.linalg.norm(drawn - true) <= 2.0, (name, drawn, true)
        # and the marker is in the picture there: the largest marker blob near the corner
        near = [k for k in range(1, len(stats)) if np.linalg.norm(centroids[k] / scale - true) < 6]
        assert near, name
        blob = max(near, key=lambda k: stats[k, cv2.CC_STAT_AREA])
        assert np.linalg.norm(centroids[blob] / scale - true) <= 2.0, name
    table = report["table"]
    assert abs(table["height"]) < 0.001 and table["tilt_deg"] < 0.5 and table["rms"] < 0.002


def test_calibrate_table_fits_the_height_and_writes_a_copy(tmp_path):
    cal = tmp_path / "cal.yaml"
    assert iosg("calibrate", "sim", "--out", str(cal)).returncode == 0
    text = cal.read_text().replace("table_height: 0.0", "table_height: 0.02")
    cal.write_text(text)
    out = tmp_path / "fitted.yaml"
    res = iosg("calibrate", "table", "--camera", "sim", "--camera-opt", f"scene={SCENE}", "--calibration", str(cal),
               "--out", str(out))
    assert res.returncode == 0, res.stderr
    assert "table_height: 0.0000" in res.stdout or "table_height: -0.0000" in res.stdout
    from iosg_cli.real.calibration import load_calibration

    assert abs(load_calibration(out).table_height) < 0.001
    assert cal.read_text() == text                                   # the input is never replaced
    same = iosg("calibrate", "table", "--camera", "sim", "--camera-opt", f"scene={SCENE}", "--calibration", str(cal),
                "--out", str(cal))
    assert same.returncode == 2 and "replace the input" in same.stderr


def test_a_robot_driver_plugin_is_found_through_its_entry_point(tmp_path):
    site = tmp_path / "site"
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    res = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation",
                          "--target", str(site), os.path.join(root, "plugins", "iosg-plugin-example")],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    env = {**os.environ, "PYTHONPATH": str(site)}
    listed = subprocess.run([sys.executable, "-m", "iosg_cli", "plugins", "list"], capture_output=True, text=True,
                            env=env)
    assert any("command-log" in line and "plugin iosg-plugin-example" in line and "loaded" in line
               for line in listed.stdout.splitlines()), listed.stdout
    log = tmp_path / "commands.jsonl"
    run = subprocess.run([sys.executable, "-m", "iosg_cli", "run-real", "--camera", "sim", "--camera-opt",
                          f"scene={SCENE}", "--robot", "command-log", "--robot-opt", f"path={log}", "--max-motions",
                          "2", "--out", str(tmp_path / "run.json")], capture_output=True, text=True, env=env)
    assert run.returncode == 0, run.stderr
    sent = [json.loads(line) for line in log.read_text().splitlines()]
    report = json.loads((tmp_path / "run.json").read_text())
    assert sent == [s["command"] for s in report["steps"]] and len(sent) == report["motions"] == 2


def test_help_of_the_new_commands():
    for cmd in (["run-real", "--help"], ["calibrate", "--help"], ["calibrate", "check", "--help"],
                ["calibrate", "table", "--help"], ["calibrate", "sim", "--help"]):
        res = iosg(*cmd)
        assert res.returncode == 0 and "Usage" in res.stdout, cmd


def test_a_diverging_replay_is_detected(sim_run, tmp_path):
    record, _, _ = sim_run
    res = iosg("run-real", "--reference", str(record / "reference.npz"), "--camera", "replay", "--camera-opt",
               f"path={record}", "--robot", "dry-run", "--robot-opt", f"answers={record}", "--policy", "random")
    assert res.returncode == 2 and "the replay diverged at motion 0" in res.stderr


def test_outputs_never_replace_the_replayed_record(sim_run, tmp_path):
    record = tmp_path / "rec"
    shutil.copytree(sim_run[0], record)
    before = (record / "run.json").read_bytes()
    res = iosg("run-real", "--reference", str(record / "reference.npz"), "--camera", "replay", "--camera-opt",
               f"path={record}", "--robot", "dry-run", "--robot-opt", f"answers={record}",
               "--out", str(record / "run.json"))
    assert res.returncode == 2 and "replace the input" in res.stderr
    assert (record / "run.json").read_bytes() == before


def _one_motion(tmp_path, name, calibration, scene="coordination-01", answers="n"):
    """One random motion on the sim camera with the sim robot: its record."""
    from iosg_cli.real.drivers import DriverContext
    from iosg_cli.real.record import RunRecorder
    from iosg_cli.real.run import RunConfig, run_real
    from iosg_cli.real.sim_drivers import SimCamera, SimRobot

    context = DriverContext(calibration=calibration, say=lambda text: None)
    camera, robot = SimCamera(context, scene=scene), SimRobot(context)
    run_real(camera, robot, calibration, camera.reference_view(),
             RunConfig(policy="random", similarity="color-hist", max_motions=1, seed=3),
             recorder=RunRecorder(tmp_path / name, {}))
    return tmp_path / name


def test_tool_offset_and_yaw_offset_reach_the_same_place(tmp_path):
    """A tool offset and a jaw yaw offset change the commands, not where the fingers go: the sim robot, which
    undoes them as a real arm's TCP would, leaves the scene as without them."""
    from dataclasses import replace

    from iosg_cli.real.calibration import ToolConfig, sim_calibration

    plain = _one_motion(tmp_path, "plain", sim_calibration())
    shifted = _one_motion(tmp_path, "shifted", replace(sim_calibration(),
                                                       tool=ToolConfig((0.01, -0.02, 0.1034), 0.5)))
    a, b = steps_of(plain)[0], steps_of(shifted)[0]
    assert a["action"] == b["action"]
    np.testing.assert_allclose(np.array(b["command"]["position"]) - a["command"]["position"], [0.01, -0.02, 0.1034],
                               atol=1e-9)
    assert abs((b["command"]["yaw"] - a["command"]["yaw"] - 0.5 + np.pi) % (2 * np.pi) - np.pi) < 1e-9
    assert a["reply"]["held"] == b["reply"]["held"] and a["reply"]["detail"]["sim_steps"] == b["reply"]["detail"][
        "sim_steps"]
    # the same motion; contacts may still differ by rounding (1e-17 m), and a knocked object amplifies that (with
    # the motions' solver tolerance as a 0.2 mm nudge would): compare the scenes after it loosely
    after_a, after_b = np.load(plain / "frames" / "000001_depth.npy"), np.load(shifted / "frames" / "000001_depth.npy")
    assert (np.abs(after_a - after_b) > 0.002).mean() < 0.02


def test_home_and_drop_poses_end_every_command_and_a_wrong_object_is_put_down(tmp_path):
    from dataclasses import replace

    from iosg_cli.real.calibration import Poses, sim_calibration
    from iosg_cli.real.drivers import DriverContext, RobotReply
    from iosg_cli.real.env import RealEnv
    from iosg_cli.real.sim_drivers import SimCamera
    from iosg_cli.types import Action, Primitive

    class Recording:
        name = "recording"

        def __init__(self):
            self.sent = []

        def execute(self, command):
            self.sent.append(command)
            return RobotReply(command.kind == "grasp", None, {})

        def stop(self):
            pass

        def close(self):
            pass

    home, drop = (0.30, 0.30, 0.30), (0.70, 0.30, 0.05)
    cal = sim_calibration()
    cal = replace(cal, poses=Poses(home, drop))
    camera, robot = SimCamera(DriverContext(calibration=cal), scene=SCENE), Recording()
    env = RealEnv(camera, robot, cal, camera.reference_view())
    try:
        obs = env.reset()
        obs.similarity = np.zeros_like(obs.heightmaps.depth)        # nothing looks like the target
        result = env.step(Action(Primitive.GRASP, 0, 112, 112))
    finally:
        env.close()
    assert result.grasped == "object" and not result.grasped_target and env.motion_log.held_target_from.startswith(
        "similarity 0.000")
    grasp, place = robot.sent
    assert grasp.kind == "grasp" and grasp.waypoints[-1].position == home
    assert place.kind == "place" and [w.gripper for w in place.waypoints] == ["closed", "open", "open"]
    assert place.waypoints[1].position == drop and place.waypoints[-1].position == home


def test_confirm_asks_before_the_first_motion_and_a_no_stops_the_run(tmp_path):
    record = tmp_path / "rec"
    res = subprocess.run([sys.executable, "-m", "iosg_cli", "run-real", "--camera", "sim", "--camera-opt",
                          f"scene={SCENE}", "--robot", "dry-run", "--robot-opt", "answers=t", "--confirm",
                          "--record", str(record)], input="n\n", capture_output=True, text=True)
    assert res.returncode == 1, res.stderr
    assert "send " in res.stdout and "declined" in res.stderr and "dry-run " not in res.stdout
    assert json.loads((record / "run.json").read_text())["status"] == "stopped"
