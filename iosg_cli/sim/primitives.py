"""PUSH and GRASP as the conventions define them (README, Conventions), executed with the floating hand."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from iosg_cli.sim.gripper import HOME, Gripper


@dataclass(frozen=True)
class PrimitiveConfig:
    push_length: float = 0.10       # metres along (cos theta, sin theta)
    push_speed: float = 0.15        # m/s
    push_clearance: float = 0.005   # fingertips this far above the local surface
    min_push_height: float = 0.01   # fingertips never lower than this above the table
    grasp_depth: float = 0.03       # descend this far below the local surface
    min_grasp_height: float = 0.008
    approach_height: float = 0.30   # free space above the clutter (the most the hand ever rises)
    clearance: float = 0.03         # the hand starts and ends this far above the tallest object
    lift: float = 0.15              # a grasp lifts at least this far above where it closed
    descend_speed: float = 0.35
    lift_speed: float = 0.35
    close_time: float = 0.30        # seconds for the fingers to close
    held_height: float = 0.10       # an object above this after the lift is held
    blocked_error: float = 0.004    # z tracking error that means the fingers sit on something


@dataclass
class PrimitiveOutcome:
    primitive: str
    start: np.ndarray
    end: np.ndarray
    held_body: int | None = None
    blocked: bool = False
    sim_steps: int = 0
    details: dict = field(default_factory=dict)


class Mover:
    """Straight-line, speed-limited moves of the hand, stepping the simulation."""

    def __init__(self, client, gripper: Gripper, time_step: float, cfg: PrimitiveConfig):
        self.p, self.g, self.dt, self.cfg = client, gripper, time_step, cfg
        self.steps = 0
        self.pos = np.array(gripper.tcp())
        self.yaw = 0.0
        self.opening = gripper.cfg.max_opening

    def teleport(self, pos, yaw, opening):
        self.g.teleport(pos, yaw, opening)
        self.pos, self.yaw, self.opening = np.array(pos, dtype=float), yaw, opening

    def step(self, n: int = 1):
        for _ in range(n):
            self.p.stepSimulation()
        self.steps += n

    def move(self, target, speed: float, stop_when_blocked: bool = False, finger_force: float | None = None) -> bool:
        """Move the TCP to ``target``; returns True if it stopped early on an obstacle."""
        target = np.asarray(target, dtype=float)
        start = self.pos.copy()
        n = max(1, int(math.ceil(np.linalg.norm(target - start) / speed / self.dt)))
        blocked_steps = 0
        for k in range(1, n + 1):
            cmd = start + (target - start) * (k / n)
            self.g.hold(cmd, self.yaw, self.opening, finger_force)
            self.step()
            if stop_when_blocked:
                actual = self.g.tcp()
                if actual[2] - cmd[2] > self.cfg.blocked_error:
                    blocked_steps += 1
                    if blocked_steps >= 3:
                        self.pos = actual.copy()
                        self.pos[2] += 0.001
                        self.g.hold(self.pos, self.yaw, self.opening, finger_force)
                        self.step(5)
                        return True
                else:
                    blocked_steps = 0
            self.pos = cmd
        # let the joints catch up
        for _ in range(40):
            if np.linalg.norm(self.g.tcp() - self.pos) < 0.001:
                break
            self.g.hold(self.pos, self.yaw, self.opening, finger_force)
            self.step()
        return False

    def set_opening(self, opening: float, duration: float, finger_force: float | None = None):
        self.opening = opening
        for _ in range(max(1, int(duration / self.dt))):
            self.g.hold(self.pos, self.yaw, opening, finger_force)
            self.step()

    def go_home(self):
        self.teleport(HOME, 0.0, self.g.cfg.max_opening)


def free_height(cfg: PrimitiveConfig, top: float | None) -> float:
    """Where the hand moves freely: ``clearance`` above the tallest object (``top``), at most the approach height."""
    if top is None or not np.isfinite(top):
        return cfg.approach_height
    return float(min(cfg.approach_height, max(top, 0.0) + cfg.clearance))


def push(mover: Mover, position, theta: float, surface_height: float, top: float | None = None) -> PrimitiveOutcome:
    """Closed fingers placed just above the local surface, moved 0.10 m along theta.

    The hand comes down from, and goes back up to, :func:`free_height` above the clutter (``top``: the
    highest point of any object; None means the full approach height)."""
    cfg = mover.cfg
    over = free_height(cfg, top)
    direction = np.array([math.cos(theta), math.sin(theta), 0.0])
    z = max(surface_height + cfg.push_clearance, cfg.min_push_height)
    start = np.array([position[0], position[1], z])
    end = start + direction * cfg.push_length
    steps0 = mover.steps
    # the hand's broad side (its y axis) faces the push direction
    mover.teleport([start[0], start[1], max(over, z)], theta + math.pi / 2, 0.0)
    blocked = mover.move(start, cfg.descend_speed, stop_when_blocked=True)
    actual_start = mover.pos.copy()
    mover.move(np.array([end[0], end[1], mover.pos[2]]), cfg.push_speed)
    mover.move(np.array([mover.pos[0], mover.pos[1], max(over, mover.pos[2])]), cfg.lift_speed)
    mover.go_home()
    return PrimitiveOutcome("push", actual_start, end, None, blocked, mover.steps - steps0,
                            {"planned_height": z, "free_height": over})


def grasp(mover: Mover, position, theta: float, surface_height: float, bodies: list[int],
          top: float | None = None) -> PrimitiveOutcome:
    """Top-down grasp, jaw closing along theta: open, descend, close, lift; report the held body.

    The hand comes down from :func:`free_height` and lifts to it, and at least ``lift`` above where it closed."""
    cfg = mover.cfg
    over = free_height(cfg, top)
    g = mover.g
    z = max(surface_height - cfg.grasp_depth, cfg.min_grasp_height)
    start = np.array([position[0], position[1], z])
    steps0 = mover.steps
    mover.teleport([start[0], start[1], max(over, z)], theta, g.cfg.max_opening)
    blocked = mover.move(start, cfg.descend_speed, stop_when_blocked=True)
    reached = mover.pos.copy()
    mover.set_opening(0.0, cfg.close_time)
    lift_to = min(cfg.approach_height, max(over, reached[2] + cfg.lift))
    mover.move(np.array([reached[0], reached[1], lift_to]), cfg.lift_speed)
    mover.step(10)
    held = held_body(mover.p, g, bodies, cfg.held_height)
    return PrimitiveOutcome("grasp", reached, mover.pos.copy(), held, blocked, mover.steps - steps0,
                            {"planned_height": z, "free_height": over, "opening_after_close": g.opening()})


def held_body(client, gripper: Gripper, bodies: list[int], min_height: float) -> int | None:
    """The object lifted above ``min_height`` and touched by the fingers, if any."""
    best, best_contacts = None, 0
    for body in bodies:
        pos, _ = client.getBasePositionAndOrientation(body)
        if pos[2] < min_height:
            continue
        contacts = 0
        for link in gripper.finger_links():
            if client.getContactPoints(bodyA=gripper.body, bodyB=body, linkIndexA=link):
                contacts += 1
        if contacts > best_contacts:
            best, best_contacts = body, contacts
    return best
