"""The ``sim`` camera and robot: the simulator standing in for the hardware, for tests and rehearsal.

Both run in one ``SimWorld`` (shared through the ``DriverContext``): the camera renders its RGB-D frames
and the robot executes each ``RobotCommand`` as the hardware would get it, robot frame = simulator world.
The scene comes from the camera's (or the robot's) ``scene`` option: a scene file or a shipped name.
"""

from __future__ import annotations

import math

import numpy as np

from iosg_cli.errors import IosgError
from iosg_cli.real.drivers import DriverContext, Frame, Intrinsics, RobotCommand, RobotError, RobotReply
from iosg_cli.types import Action, Primitive

_KEY = "sim-world"


class SimWorld:
    """A simulated tabletop loaded with one scene, settled with ``seed``'s noise."""

    def __init__(self, scene: str, seed: int = 0, motion=None):
        from iosg_cli.scene.loader import load_scene
        from iosg_cli.scene.shipped import scene_files
        from iosg_cli.sim.env import SimConfig, TabletopEnv

        files = scene_files([str(scene)])
        if len(files) != 1:
            raise IosgError(f"scene {scene!r} names {len(files)} scene files", source="--camera-opt scene",
                            fix="give one scene file or one shipped scene name such as coordination-01")
        self.scene = load_scene(files[0])
        self.env = TabletopEnv(SimConfig(primitives=motion) if motion is not None else None)
        self.env.reset(self.scene, int(seed))
        report = self.env.load_report
        if report is not None and not report.valid:
            self.env.close()
            raise IosgError(f"scene {scene!r} did not settle with seed {seed}: {'; '.join(report.reasons)}",
                            source="--camera-opt scene", fix="choose another seed or scene")
        self.closed = False

    def close(self) -> None:
        if not self.closed:
            self.env.close()
            self.closed = True


def sim_world(context: DriverContext, scene: str | None, seed: int) -> SimWorld:
    """The run's simulator, made by whichever sim driver comes first (the scene must be named once)."""
    world = context.shared.get(_KEY)
    if world is None:
        if not scene:
            raise IosgError("the sim drivers need a scene", source="--camera-opt",
                            fix="add --camera-opt scene=coordination-01 (a scene file or shipped name)")
        motion = getattr(context.calibration, "motion", None)        # the primitives the commands are planned with
        world = context.shared[_KEY] = SimWorld(scene, seed, motion)
    return world


class SimCamera:
    """The simulator's RGB-D camera; its intrinsics come from the device, as a RealSense's would."""

    name = "sim"

    def __init__(self, context: DriverContext, scene: str | None = None, seed: int = 0):
        self.world = sim_world(context, scene, seed)

    def intrinsics(self) -> Intrinsics:
        info = self.world.env.camera.info()
        return Intrinsics(info.width, info.height, info.fx, info.fy, info.cx, info.cy)

    def capture(self) -> Frame:
        obs = self.world.env.observe()
        return Frame(obs.rgb.copy(), obs.depth.astype(np.float32).copy())

    def reference_view(self):
        """The scene's reference view of the target (used when ``run-real`` is given no --reference)."""
        return self.world.env.reference_view

    def close(self) -> None:
        self.world.close()


class SimRobot:
    """Executes each command in the simulator, inverting the plan back to the simulator's primitive.

    Reports ``held`` and, as a stand-in for an operator's check, whether the held object is the target
    (``report_target=false`` leaves that to iosg's similarity rule, as a robot that cannot tell)."""

    name = "sim"

    def __init__(self, context: DriverContext, scene: str | None = None, seed: int = 0, report_target: bool = True):
        self.world = sim_world(context, scene, seed)
        self.calibration = context.calibration
        self.report_target = bool(report_target)

    def execute(self, command: RobotCommand) -> RobotReply:
        cal = self.calibration
        if cal is None:
            raise RobotError("the sim robot needs the run's calibration", source="robot sim",
                             fix="create it through run-real or give DriverContext(calibration=...)")
        if command.kind == "place":           # the simulator took the held object away after the grasp
            return RobotReply(False, False, {"placed": True})
        env, m, off, table = self.world.env, cal.motion, cal.tool.offset, cal.table_height
        x, y, z = (command.position[0] - off[0], command.position[1] - off[1], command.position[2] - off[2] - table)
        yaw = command.yaw - cal.tool.yaw_offset
        if command.kind == "push":
            primitive, theta, surface = Primitive.PUSH, yaw - math.pi / 2, z - m.push_clearance
        elif command.kind == "grasp":
            primitive, theta, surface = Primitive.GRASP, yaw, z + m.grasp_depth
        else:
            raise RobotError(f"unknown primitive {command.kind!r}", source="robot sim", fix="send push or grasp")
        top = command.free_height - off[2] - table - m.clearance
        action = Action(primitive, 0, 0, 0)
        result = env.perform(action, np.array([x, y, 0.0]), theta, surface, top)
        held = result.grasped is not None
        detail = {"object": result.grasped, "sim_steps": result.outcome.sim_steps,
                  "anomalies": [a.to_dict() for a in result.anomalies if a.invalidates]}
        if not held:
            return RobotReply(False, False, detail)
        return RobotReply(True, bool(result.grasped_target) if self.report_target else None, detail)

    def stop(self) -> None:
        """Nothing moves between commands in the simulator."""

    def close(self) -> None:
        self.world.close()


__all__ = ["SimWorld", "SimCamera", "SimRobot", "sim_world"]
