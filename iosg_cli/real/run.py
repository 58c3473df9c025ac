"""``iosg run-real``'s loop: the paper's search-and-grasp task on a camera and robot, through ``rollout``.

segment -> similarity S -> heightmaps -> policy -> robot command -> driver, until the target is held or the
motion limit; every step recorded when a recorder is given. Any fault (a driver that stops answering, an
unsafe action, the operator declining, Ctrl-C, SIGTERM or SIGHUP inside ``stop_signals_interrupt``) stops the robot
safely, marks the record and is raised again.
"""

from __future__ import annotations

import signal
import threading
import time
import zipfile
import zlib
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from iosg_cli.errors import IosgError
from iosg_cli.real.calibration import Calibration, dump_calibration
from iosg_cli.real.drivers import Camera, DriverError, OperatorStop, Robot, RobotCommand, UnsafeAction
from iosg_cli.real.env import RealEnv, RealEnvConfig
from iosg_cli.types import ReferenceView


STOP_SIGNALS = (signal.SIGTERM, signal.SIGHUP)


class SignalInterrupt(KeyboardInterrupt):
    """A stop signal (SIGTERM, SIGHUP) taken as Ctrl-C: the robot is told to stop and the record marked
    interrupted; the command exits with 128 + the signal's number."""

    def __init__(self, signum: int):
        self.signum = signum
        super().__init__(f"stopped by {signal.Signals(signum).name}")


@contextmanager
def stop_signals_interrupt():
    """Inside, in the main thread, SIGTERM and SIGHUP raise ``SignalInterrupt`` where the run is (mid-motion
    included); a second one during the clean-up ends the process. A signal the caller ignores stays ignored."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        for number in STOP_SIGNALS:
            signal.signal(number, signal.SIG_DFL)
        raise SignalInterrupt(signum)

    previous = {number: signal.getsignal(number) for number in STOP_SIGNALS}
    for number, old in previous.items():
        if old is not signal.SIG_IGN:
            signal.signal(number, handler)
    try:
        yield
    finally:
        for number, old in previous.items():
            signal.signal(number, old if old is not None else signal.SIG_DFL)


@dataclass
class RunConfig:
    policy: str = "iosg-coordinator"
    policy_options: dict = field(default_factory=dict)
    similarity: str | None = "tsn"
    segmenter: str = "depth"
    similarity_model: str | None = None
    max_motions: int = 15
    seed: int = 0
    target_threshold: float = 0.5


@dataclass
class RealScene:
    """What the task and the rollout need of a 'scene' on a real table: a name, the task and the motion limit."""

    max_motions: int = 15
    name: str = "real"
    task: str = "search-and-grasp"

    def motion_limit(self, n_cluster: int | None = None) -> int:
        return int(self.max_motions)


@dataclass
class RunResult:
    success: bool
    motions: int
    reason: str
    steps: list = field(default_factory=list)
    seconds: float = 0.0

    def to_dict(self) -> dict:
        return {"success": self.success, "motions": self.motions, "reason": self.reason,
                "seconds": round(self.seconds, 3), "steps": self.steps}


def load_reference(path: str | Path, mask: str | Path | None = None) -> ReferenceView:
    """The target's reference: a photo (PNG/JPEG; its alpha channel, or ``mask``, marks the target; else the whole
    image) or a recorded ``reference.npz`` (rgb, depth, mask)."""
    import cv2

    path = Path(path)
    if path.is_dir():
        raise IosgError("is a folder, not a reference image", source=str(path),
                        fix="give a PNG or JPEG of the target, or a run-real record's reference.npz")
    if not path.is_file():
        raise IosgError("reference image not found", source=str(path), fix="give a PNG or JPEG of the target")
    if path.suffix.lower() == ".npz":
        try:
            with np.load(path, allow_pickle=False) as data:
                view = ReferenceView(np.asarray(data["rgb"], np.uint8), np.asarray(data["depth"], np.float32),
                                     np.asarray(data["mask"], bool))
        except KeyError as exc:
            raise IosgError(f"not a reference view: {exc}", source=str(path),
                            fix="give a reference.npz from a run-real record, or a PNG/JPEG") from None
        except (ValueError, OSError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
            raise IosgError(f"cannot read it, it is cut short or damaged ({exc})", source=str(path),
                            fix="give an undamaged reference.npz from a run-real record (copy it again), or a "
                                "PNG/JPEG of the target") from None
        size = view.rgb.shape[:2]
        for name, array, shape in (("rgb", view.rgb, (*size, 3)), ("depth", view.depth, size),
                                   ("mask", view.mask, size)):
            if array.shape != shape:                  # an rgb not (H, W, 3) fails here first
                expected = "(H, W, 3)" if view.rgb.ndim != 3 else str(shape)
                raise IosgError(f"not a reference view: {name} has shape {array.shape}, expected {expected}",
                                source=str(path), field=name,
                                fix="give a reference.npz from a run-real record (rgb (H, W, 3), depth and mask "
                                    "(H, W)), or a PNG/JPEG")
        _check_reference_depth(view.depth, path)
    else:
        img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if img is None or img.ndim not in (2, 3):
            raise IosgError("cannot read the reference image", source=str(path), fix="give a PNG or JPEG file")
        if img.ndim == 2:
            img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
        if img.dtype != np.uint8:
            img = (img / 257).astype(np.uint8) if img.dtype == np.uint16 else img.astype(np.uint8)
        alpha = img[..., 3] > 127 if img.shape[2] == 4 else None
        rgb = cv2.cvtColor(img[..., :3], cv2.COLOR_BGR2RGB)
        view = ReferenceView(rgb, np.zeros(rgb.shape[:2], np.float32),
                             alpha if alpha is not None else np.ones(rgb.shape[:2], bool))
    if mask is not None:
        m = cv2.imread(str(mask), cv2.IMREAD_GRAYSCALE)
        if m is None or m.shape != view.rgb.shape[:2]:
            raise IosgError("cannot read the mask, or it differs in size from the reference image", source=str(mask),
                            fix="give a grey PNG of the reference's size, non-zero on the target")
        view.mask = m > 0
    if view.rgb.ndim != 3 or view.mask.shape != view.rgb.shape[:2] or not view.mask.any():
        raise IosgError("the reference marks no target pixel", source=str(mask or path),
                        fix="give a mask (or alpha channel) that is non-zero on the target")
    return view


def _check_reference_depth(depth: np.ndarray, path: Path) -> None:
    """Refuse a reference depth with NaN or infinite values: a reference marks missing depth with 0 (the recorder
    writes it so), and the similarity network cannot use a NaN."""
    bad = ~np.isfinite(depth)
    if bad.any():
        row, col = (int(v) for v in np.argwhere(bad)[0])
        raise IosgError(f"not a reference view: its depth has {int(bad.sum())} NaN or infinite value(s), the first at "
                        f"row {row}, column {col}", source=str(path), field="depth",
                        fix="give the reference.npz of a run-real record (missing depth is 0 there, never NaN), or a "
                            "PNG/JPEG of the target")


def reference_picture(view: ReferenceView, size: int = 128) -> np.ndarray:
    from iosg_cli.sim.env import square_crop

    return square_crop(view, size)


class _Timed:
    """A policy wrapper timing ``act``; ``seen`` keeps, with that time, the log of the observation it acted on
    (``latest``, filled by perception). Everything else is passed through."""

    def __init__(self, policy, latest: dict):
        self._policy, self._latest = policy, latest
        self.name, self.privileged = policy.name, getattr(policy, "privileged", False)
        self.seen: dict = {}

    def reset(self, context):
        self._policy.reset(context)

    def act(self, obs):
        started = time.perf_counter()
        action = self._policy.act(obs)
        self.seen = dict(self._latest, decide_s=time.perf_counter() - started)
        return action

    def __getattr__(self, name):
        return getattr(self._policy, name)


def make_run_policy(config: RunConfig):
    from iosg_cli.policy import POLICIES

    factory = POLICIES.get(config.policy)
    policy = factory(**config.policy_options)
    if getattr(policy, "privileged", False):
        raise IosgError(f"policy {config.policy!r} is privileged: it needs the simulator's ground truth",
                        source="--policy", fix="use a learned policy (iosg-coordinator, gti-coordinator) or random")
    return policy


def run_real(camera: Camera, robot: Robot, calibration: Calibration, reference: ReferenceView, config: RunConfig,
             *, recorder=None, confirm: Callable[[RobotCommand], bool] | None = None,
             on_step: Callable[[dict], None] | None = None) -> RunResult:
    """Run the task once; returns what happened. Drivers are stopped and closed whatever happens."""
    from iosg_cli.evaluation.record import panel
    from iosg_cli.perception.pipeline import make_perceiver
    from iosg_cli.rollout import rollout
    from iosg_cli.tasks.task import SearchAndGraspTask

    started = time.perf_counter()
    env = None
    try:
        picture = reference_picture(reference)
        policy = make_run_policy(config)
        env = RealEnv(camera, robot, calibration, reference, picture, RealEnvConfig(config.target_threshold),
                      confirm, recorder)
        if recorder is not None:
            recorder.calibration(dump_calibration(calibration))
            recorder.camera(env.intrinsics)
            recorder.reference(reference, picture)
        latest: dict = {}                   # the last observation's frame log and perception time
        base = make_perceiver(config.similarity, config.segmenter, config.similarity_model)

        def perceive(obs, truth=None):
            t0 = time.perf_counter()
            obs = base(obs, truth)
            log = env.frame_log
            latest.clear()
            latest.update(frame=log.frame, depth_repair=log.depth_repair, capture_s=log.capture_s,
                          prepare_s=log.prepare_s, perceive_s=time.perf_counter() - t0)
            return obs

        steps: list[dict] = []
        push_length = calibration.motion.push_length

        def on_observation(k, obs, action):
            if recorder is not None:
                recorder.picture(k, panel(obs, action, push_length))
                recorder.maps(k, obs)

        timed = _Timed(policy, latest)

        def step_record(t) -> None:
            log, seen = env.motion_log, timed.seen
            timings = {k: round(float(seen.get(k, 0.0)), 4)
                       for k in ("capture_s", "prepare_s", "perceive_s", "decide_s")}
            timings["execute_s"] = round(log.execute_s, 4)
            record = {"index": t.index, "frame": seen.get("frame"), "action": t.action.to_dict(),
                      "command": log.command.to_dict() if log.command else None,
                      "reply": log.reply.to_dict() if log.reply else None,
                      "held_target": bool(t.result.grasped_target), "held_target_from": log.held_target_from,
                      "decision": dict(t.info), "depth_repair": seen.get("depth_repair"), "timings": timings,
                      "done": t.done, "success": t.success}
            if log.place is not None:
                record["place"] = {"command": log.place.to_dict(),
                                   "reply": log.place_reply.to_dict() if log.place_reply else None}
            steps.append(record)
            if recorder is not None:
                recorder.step(record)
            if on_step is not None:
                on_step(record)

        scene = RealScene(config.max_motions)
        episode = rollout(env, scene, timed, SearchAndGraspTask(scene), seed=np.random.default_rng(config.seed),
                          perceive=perceive, on_step=step_record, on_observation=on_observation,
                          scene_name="real")
        result = RunResult(episode.success, episode.motions, episode.reason, steps, time.perf_counter() - started)
        if recorder is not None:
            recorder.status("finished", outcome={k: v for k, v in result.to_dict().items() if k != "steps"})
        _safe_stop(robot)
        return result
    except BaseException as exc:
        _safe_stop(robot)
        if recorder is not None:
            status = "interrupted" if isinstance(exc, KeyboardInterrupt) else (
                "stopped" if isinstance(exc, OperatorStop) else "failed")
            kind = ("unsafe action" if isinstance(exc, UnsafeAction) else "driver fault"
                    if isinstance(exc, DriverError) else type(exc).__name__)
            pending = env.motion_log.command if env is not None else None
            recorder.status(status, message=str(exc) or type(exc).__name__, fault=kind,
                            motions_done=env.motions if env is not None else 0,
                            last_command=pending.to_dict() if pending is not None else None)
        raise
    finally:
        if recorder is not None:
            recorder.close()
        for driver in (camera, robot):
            try:
                driver.close()
            except Exception:         # a driver that fails to close must not hide the run's outcome
                pass


def _safe_stop(robot: Robot) -> None:
    try:
        robot.stop()
    except BaseException:
        pass


__all__ = ["run_real", "RunConfig", "RunResult", "RealScene", "load_reference", "make_run_policy", "SignalInterrupt",
           "stop_signals_interrupt"]
