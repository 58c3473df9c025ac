"""``RealEnv``: the Environment protocol on a camera and a robot driver, so that ``rollout`` runs on hardware.

observe: capture -> depth repair -> the workspace in view, at its heights, its corners in the image (else refused) ->
heightmaps (calibration: intrinsics, camera-to-robot, workspace, table).
step: action -> robot command (``motion.plan_command``, safety-checked) -> [operator confirms] -> driver -> reply.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from iosg_cli.env import LoadReport, MotionOutcome, StepResult
from iosg_cli.geometry import project_heightmaps
from iosg_cli.real.calibration import Calibration
from iosg_cli.real.depth import repair_depth
from iosg_cli.real.drivers import (Camera, CameraError, Intrinsics, OperatorStop, Robot, RobotCommand, RobotError,
                                   RobotReply, non_finite)
from iosg_cli.real.motion import plan_command, plan_place
from iosg_cli.real.visibility import workspace_in_box, workspace_in_image
from iosg_cli.types import Action, Observation, Primitive, ReferenceView


@dataclass
class RealEnvConfig:
    target_threshold: float = 0.5     # S near a grasp above which a held object counts as the target, when the
                                      # robot cannot tell (its reply's held_target is None)
    target_radius_px: int = 3


@dataclass
class FrameLog:
    """How the last observation was made."""

    frame: int | None = None          # its index in the record
    capture_s: float = 0.0            # the driver's capture
    depth_repair: dict = field(default_factory=dict)
    prepare_s: float = 0.0            # recording the frame, depth repair and heightmaps


@dataclass
class MotionLog:
    """What the last motion sent and got back."""

    command: RobotCommand | None = None
    reply: RobotReply | None = None
    held_target_from: str = ""
    execute_s: float = 0.0
    place: RobotCommand | None = None         # after a grasp that held something else than the target
    place_reply: RobotReply | None = None


def check_frame(frame, intrinsics: Intrinsics, source: str) -> tuple[np.ndarray, np.ndarray]:
    """(rgb, depth) of a driver's frame, checked against the intrinsics (uint8 colour, depth of the same size)."""
    k = intrinsics
    rgb, depth = np.asarray(frame.rgb), np.asarray(frame.depth)
    if rgb.ndim != 3 or rgb.shape[2] < 3 or rgb.dtype != np.uint8:
        raise CameraError(f"the colour frame has shape {rgb.shape} and type {rgb.dtype}", source=source,
                          fix="the driver must give (h, w, 3) uint8 RGB")
    if rgb.shape[:2] != (k.height, k.width) or depth.shape != (k.height, k.width):
        raise CameraError(f"the frame is {rgb.shape[1]}x{rgb.shape[0]} (depth {depth.shape[::-1]}), the "
                          f"intrinsics {k.width}x{k.height}", source=source,
                          fix="use the intrinsics of the stream as it is captured (depth aligned to colour)")
    return np.ascontiguousarray(rgb[..., :3]), depth.astype(np.float32)


def prepare_depth(depth: np.ndarray, calibration: Calibration, region: np.ndarray, source: str):
    """Depth outside the calibration's range marked missing, then small holes filled (``repair_depth``)."""
    near, far = calibration.depth_range
    depth = np.where((depth < near) | (depth > far), 0.0, depth).astype(np.float32)
    d = calibration.depth
    return repair_depth(depth, d.max_hole_area, d.max_invalid, source=source, region=region,
                        max_region_invalid=d.max_workspace_invalid)


def resolve_intrinsics(calibration: Calibration, camera: Camera) -> Intrinsics:
    """The calibration's intrinsics, or the camera's own when the calibration says ``from-device``."""
    if calibration.intrinsics is not None:
        return calibration.intrinsics
    own = camera.intrinsics()
    if own is None:
        raise CameraError(f"camera {camera.name!r} cannot give its intrinsics", source=calibration.source,
                          field="camera.intrinsics", fix="write width, height, fx, fy, cx, cy in the calibration")
    return own


def workspace_region(intrinsics: Intrinsics, calibration: Calibration) -> np.ndarray:
    """Camera pixels whose ray meets the table plane inside the workspace (where depth matters)."""
    pose = np.asarray(calibration.camera_to_robot, dtype=np.float64)
    u, v = np.meshgrid(np.arange(intrinsics.width), np.arange(intrinsics.height))
    rays = np.stack([(u - intrinsics.cx) / intrinsics.fx, (v - intrinsics.cy) / intrinsics.fy,
                     np.ones_like(u, dtype=np.float64)], axis=-1) @ pose[:3, :3].T
    origin, table = pose[:3, 3], calibration.table_height
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (table - origin[2]) / rays[..., 2]
    x, y = origin[0] + t * rays[..., 0], origin[1] + t * rays[..., 1]
    ws = calibration.workspace
    return (t > 0) & (x >= ws.x[0]) & (x <= ws.x[1]) & (y >= ws.y[0]) & (y <= ws.y[1])


class RealEnv:
    """A real (or simulated-as-real) tabletop seen through ``camera`` and acted on through ``robot``."""

    def __init__(self, camera: Camera, robot: Robot, calibration: Calibration, reference: ReferenceView,
                 reference_picture: np.ndarray | None = None, config: RealEnvConfig | None = None,
                 confirm: Callable[[RobotCommand], bool] | None = None, recorder=None):
        self.camera, self.robot, self.calibration = camera, robot, calibration
        self.reference, self.reference_picture = reference, reference_picture
        self.config = config or RealEnvConfig()
        self.confirm, self.recorder = confirm, recorder
        self.workspace = calibration.workspace
        self.load_report: LoadReport | None = None
        self.intrinsics = resolve_intrinsics(calibration, camera)
        self.camera_info = calibration.camera_info(self.intrinsics)
        self.region = workspace_region(self.intrinsics, calibration)
        self.corners: dict | None = None  # the workspace's corners in the image: fixed by the calibration, checked once
        self.motions = 0
        self.frame_log, self.motion_log = FrameLog(), MotionLog()
        self._last: Observation | None = None

    def reset(self, scene=None, seed=None) -> Observation:
        self.motions = 0
        return self.observe()

    def observe(self) -> Observation:
        started = time.perf_counter()
        frame = self.camera.capture()
        captured = time.perf_counter()
        source = f"camera {self.camera.name}"
        rgb, depth = check_frame(frame, self.intrinsics, source)
        index = self.recorder.frame(rgb, depth) if self.recorder is not None else None
        depth, repair = prepare_depth(depth, self.calibration, self.region, source)
        workspace_in_box(depth, self.camera_info, self.calibration)       # never act on a workspace out of sight
        if self.corners is None:                                          # nor on one only partly in sight
            self.corners = workspace_in_image(self.camera_info, self.calibration)
        heightmaps = project_heightmaps(rgb, depth, self.camera_info, self.workspace)
        obs = Observation(rgb=rgb, depth=depth, camera=self.camera_info, heightmaps=heightmaps,
                          workspace=self.workspace, reference=self.reference_picture, reference_view=self.reference)
        self.frame_log = FrameLog(index, captured - started, repair.to_dict(), time.perf_counter() - captured)
        self._last = obs
        return obs


    def step(self, action: Action) -> StepResult:
        obs = self._last if self._last is not None else self.observe()
        command = plan_command(action, obs.heightmaps.depth, self.calibration, self.motions)
        self.motion_log = MotionLog(command)
        if self.confirm is not None and not self.confirm(command):
            raise OperatorStop(f"the operator declined {command.kind} {command.index}")
        started = time.perf_counter()
        reply = self._checked(self.robot.execute(command), command)
        self.motion_log.execute_s = time.perf_counter() - started
        self.motions += 1
        self._last = None
        held_target, source = self._held_target(action, reply, obs)
        self.motion_log.reply, self.motion_log.held_target_from = reply, source
        if reply.held and not held_target:                  # put it away before looking again
            place = plan_place(self.calibration, command.index, command.yaw)
            self.motion_log.place = place
            self.motion_log.place_reply = self._checked(self.robot.execute(place), place)
        position = np.asarray(command.position, float)
        outcome = MotionOutcome(command.kind, position, np.asarray(command.end, float),
                                held="object" if reply.held else None, details=dict(reply.detail))
        return StepResult(action, outcome, grasped="object" if reply.held else None, grasped_target=held_target)

    def _checked(self, reply, command: RobotCommand) -> RobotReply:
        """The driver's reply, refused unless it is a RobotReply (held a bool, held_target a bool or None, detail a
        dict) whose numbers are all finite."""
        source = f"robot {self.robot.name}"
        if not isinstance(reply, RobotReply):
            raise RobotError(f"the driver returned {type(reply).__name__}, not a RobotReply", source=source,
                             fix="fix the robot driver")
        for name, value, kinds, what in (("held", reply.held, (bool, np.bool_), "true or false"),
                                         ("held_target", reply.held_target, (bool, np.bool_, type(None)),
                                          "true, false or None"), ("detail", reply.detail, dict, "a dict")):
            if not isinstance(value, kinds):
                raise RobotError(f"the reply to {command.kind} {command.index} has {name} = {value!r:.80}, not {what}",
                                 source=source, fix="fix the robot driver: RobotReply(held=bool, held_target=bool or "
                                                    "None, detail=dict)")
        where = non_finite(reply.detail, "detail")
        if where is not None:
            raise RobotError(f"the reply to {command.kind} {command.index} has a number that is not finite at {where}",
                             source=source, fix="fix the robot driver or controller: a reply's numbers must be finite "
                                                "(null where a value is unknown)")
        return reply

    def _held_target(self, action: Action, reply: RobotReply, obs: Observation) -> tuple[bool, str]:
        if action.primitive != Primitive.GRASP or not reply.held:
            return False, "nothing held"
        if reply.held_target is not None:
            return bool(reply.held_target), "robot"
        if obs.similarity is None:
            return True, "no similarity map: any held object"
        r = self.config.target_radius_px
        patch = obs.similarity[max(0, action.i - r):action.i + r + 1, max(0, action.j - r):action.j + r + 1]
        score = float(patch.max()) if patch.size else 0.0
        return score >= self.config.target_threshold, f"similarity {score:.3f} at the grasp"

    def observation(self) -> Observation | None:
        return self._last

    def close(self) -> None:
        self.camera.close()
        self.robot.close()


__all__ = ["RealEnv", "RealEnvConfig", "FrameLog", "MotionLog", "resolve_intrinsics", "workspace_region",
           "check_frame", "prepare_depth"]
