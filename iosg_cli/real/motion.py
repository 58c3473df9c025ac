"""An action (primitive, r, i, j) on a heightmap -> a ``RobotCommand`` in the robot frame, and its safety check.

The same rules as the simulator's primitives (DESIGN.md, Conventions): a push starts ``push_clearance`` above
the local surface and moves ``push_length`` along (cos theta, sin theta) with the hand's broad side facing the
push; a grasp closes ``grasp_depth`` below the local surface with the jaws closing along theta. The hand moves
freely ``clearance`` above the highest point of the heightmap (at most ``approach_height``).
"""

from __future__ import annotations

import math

import numpy as np

from iosg_cli.geometry import action_pose, local_height
from iosg_cli.real.calibration import Calibration
from iosg_cli.real.drivers import RobotCommand, UnsafeAction, Waypoint, check_finite
from iosg_cli.sim.primitives import free_height
from iosg_cli.types import Action, Primitive


def plan_command(action: Action, depth_hm: np.ndarray, cal: Calibration, index: int = 0) -> RobotCommand:
    """The robot command of ``action`` on the depth heightmap it was chosen on (heights above the table)."""
    ws, m = cal.workspace, cal.motion
    try:
        position, theta = action_pose(action, depth_hm, ws)
    except ValueError as exc:
        raise UnsafeAction(str(exc), source="policy", fix="the action was not sent; this is a bug in the policy") \
            from None
    radius = max(1, int(round(0.004 / ws.resolution)))
    surface = local_height(depth_hm, action.i, action.j, radius)
    top = float(np.max(depth_hm)) if depth_hm.size else None
    over = free_height(m, top)
    table = cal.table_height
    direction = (math.cos(theta), math.sin(theta))
    x, y = float(position[0]), float(position[1])
    if action.primitive == Primitive.PUSH:
        z = max(surface + m.push_clearance, m.min_push_height)
        yaw, length, depth = theta + math.pi / 2, m.push_length, 0.0
        ex, ey = x + direction[0] * length, y + direction[1] * length
        path = [((x, y, max(over, z)), "closed", "normal"), ((x, y, z), "closed", "slow"),
                ((ex, ey, z), "closed", "slow"), ((ex, ey, max(over, z)), "closed", "normal")]
    else:
        z = max(surface - m.grasp_depth, m.min_grasp_height)
        yaw, length, depth = theta, 0.0, m.grasp_depth
        lift = min(m.approach_height, max(over, z + m.lift))
        path = [((x, y, max(over, z)), "open", "normal"), ((x, y, z), "close", "slow"),
                ((x, y, lift), "closed", "normal")]
    yaw = _wrap(yaw + cal.tool.yaw_offset)
    off = cal.tool.offset

    def robot(p):
        return (p[0] + off[0], p[1] + off[1], p[2] + table + off[2])

    waypoints = [Waypoint(robot(p), yaw, grip, speed) for p, grip, speed in path]
    if cal.poses.home is not None:                      # out of the camera's view before the next frame
        waypoints.append(Waypoint(_tool(cal.poses.home, cal), yaw, "closed", "normal"))
    command = RobotCommand(action.primitive.value, robot((x, y, z)), yaw, direction, length, depth,
                           over + table + off[2], tuple(waypoints), index)
    check_command(command, cal, action)
    return command


def _tool(p, cal: Calibration) -> tuple[float, float, float]:
    off = cal.tool.offset
    return (p[0] + off[0], p[1] + off[1], p[2] + off[2])


def plan_place(cal: Calibration, index: int, yaw: float = 0.0) -> RobotCommand:
    """Put down an object that is not the target: to ``poses.drop``, open, then home. Without a drop pose the
    command has no waypoints (the driver, or the operator, puts the object away)."""
    drop = cal.poses.drop
    if drop is None:
        return RobotCommand("place", (math.nan,) * 3, yaw, (0.0, 0.0), 0.0, 0.0, math.nan, (), index)
    waypoints = [Waypoint(_tool(drop, cal), yaw, "closed", "normal"), Waypoint(_tool(drop, cal), yaw, "open", "slow")]
    if cal.poses.home is not None:
        waypoints.append(Waypoint(_tool(cal.poses.home, cal), yaw, "open", "normal"))
    command = RobotCommand("place", _tool(drop, cal), yaw, (0.0, 0.0), 0.0, 0.0, _tool(drop, cal)[2],
                           tuple(waypoints), index)
    check_command(command, cal)
    return command


def _wrap(angle: float) -> float:
    """An angle in (-pi, pi]."""
    wrapped = math.atan2(math.sin(angle), math.cos(angle))
    return math.pi if wrapped == -math.pi else wrapped


def check_command(command: RobotCommand, cal: Calibration, action: Action | None = None) -> None:
    """Refuse (``UnsafeAction``) a command whose fingertips would leave the safety box or start outside the
    workspace. Checked on every waypoint, before anything is sent."""
    (x0, x1), (y0, y1), (z0, z1) = cal.safety_box()
    off = cal.tool.offset
    what = f"{command.kind} {command.index}" + (f" at pixel ({action.i}, {action.j}), r {action.r}" if action else "")
    check_finite([*command.position, command.yaw, *command.direction, command.length, command.free_height],
                 f"{what}: the command")
    sx, sy = command.position[0] - off[0], command.position[1] - off[1]
    if command.kind != "place" and not cal.workspace.contains_xy(sx, sy, margin=1e-9):
        raise UnsafeAction(f"{what} starts at x {sx:.3f}, y {sy:.3f}, outside the workspace", source=cal.source,
                           field="workspace", fix="the action was not sent; check the workspace in the calibration")
    for k, w in enumerate(command.waypoints):
        check_finite([*w.position, w.yaw], f"{what}: waypoint {k}")
        px, py, pz = (w.position[0] - off[0], w.position[1] - off[1], w.position[2] - off[2])
        for axis, value, (lo, hi) in (("x", px, (x0, x1)), ("y", py, (y0, y1)), ("z", pz, (z0, z1))):
            if not lo - 1e-9 <= value <= hi + 1e-9:
                raise UnsafeAction(f"{what}: waypoint {k} has fingertip {axis} = {value:.4f} m, outside the limits "
                                   f"[{lo:.4f}, {hi:.4f}]", source=cal.source, field=f"limits.{axis}",
                                   fix="the action was not sent; widen the limits only if the robot can safely "
                                       "reach there")


__all__ = ["plan_command", "plan_place", "check_command"]
