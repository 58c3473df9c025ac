"""PUSH and GRASP as the conventions define them (README, Conventions), executed with the floating hand."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from iosg_cli.sim.client import fast_call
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
    # Skipping the steps where the hand touches nothing (each step simulates the whole scene): a descent
    # is simulated from ``approach_buffer`` above the lowest height the hand can come down to without touching
    # anything (in the state the full descent would have it there), and after a push the hand lifts only until
    # it is ``release_gap`` clear of every object, then goes home. None: the hand comes down from, and after a
    # push lifts back to, the free height, every step simulated.
    approach_buffer: float | None = 0.025
    release_gap: float | None = 0.01
    # The fingers stop closing once they and what they touch are still (at most ``close_time``);
    # False: they close for the whole ``close_time``.
    close_until_still: bool = True
    # A grasp's lift stops being simulated once the hand has touched nothing for this many steps: it holds
    # nothing and can meet nothing on its way up, so the rest is travel (teleported). None: every step.
    free_lift: int | None = 3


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
        self.left_free = False          # the last move stopped because the hand touched nothing (``until_free``)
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

    def gap(self, bodies, within: float) -> float:
        """Distance (m) from the hand (palm and fingers) to the nearest of ``bodies``; ``within`` if none is closer."""
        gap, closest, hand = within, fast_call(self.p, "getClosestPoints"), self.g.body
        for body in bodies:
            for c in closest(bodyA=hand, bodyB=body, distance=gap):
                gap = min(gap, c[8])
        return gap

    def free_start(self, target, top: float, buffer: float) -> float:
        """The lowest height a vertical descent from ``top`` to ``target`` reaches touching nothing (rays cast down
        from the undersides of the palm and fingers find what it would come down on), plus ``buffer``; at most
        ``top``. The hand keeps the yaw and opening of the mover."""
        x, y, bottom = float(target[0]), float(target[1]), float(target[2])
        offsets = self.g.underside(self.yaw, self.opening)
        origins = offsets + np.array([x, y, top - 1e-4])
        ends = origins.copy()
        ends[:, 2] = -0.01
        lowest = bottom
        for (body, _, fraction, _, _), origin, offset in zip(self.p.rayTestBatch(origins.tolist(), ends.tolist()),
                                                             origins, offsets):
            if body < 0 or body == self.g.body:
                continue
            surface = origin[2] + (ends[0, 2] - origin[2]) * fraction
            lowest = max(lowest, surface - offset[2])
        return min(top, lowest + buffer)

    def steps_to(self, target, speed: float) -> int:
        """Steps of a move from where the TCP is commanded to ``target`` at ``speed``."""
        return max(1, int(math.ceil(np.linalg.norm(np.asarray(target, dtype=float) - self.pos) / speed / self.dt)))

    def move(self, target, speed: float, stop_when_blocked: bool = False, finger_force: float | None = None,
             until_clear: tuple | None = None, steps: int | None = None, until_free: int | None = None) -> bool:
        """Move the TCP to ``target``; returns True if it stopped early on an obstacle.

        ``until_clear=(bodies, gap)`` stops the move (no catching up) once the hand is ``gap`` from every body;
        ``until_free=n`` once the hand has had no contact (Bullet's contact points, which begin a little before
        touching) for n steps, setting ``left_free``; ``steps`` overrides the number of steps (the rest of a move
        begun elsewhere)."""
        target = np.asarray(target, dtype=float)
        start = self.pos.copy()
        n = steps or self.steps_to(target, speed)
        blocked_steps = free_steps = 0
        self.left_free = False
        contacts = fast_call(self.p, "getContactPoints") if until_free else None
        for k in range(1, n + 1):
            cmd = start + (target - start) * (k / n)
            self.g.hold(cmd, self.yaw, self.opening, finger_force)
            self.step()
            if until_clear is not None and self.gap(until_clear[0], until_clear[1]) >= until_clear[1]:
                self.pos = self.g.tcp()
                return False
            if contacts is not None:
                free_steps = 0 if contacts(bodyA=self.g.body) else free_steps + 1
                if free_steps >= until_free:
                    self.pos, self.left_free = self.g.tcp(), True
                    return False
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

    def set_opening(self, opening: float, duration: float, finger_force: float | None = None,
                    until_still: bool = False):
        """Drive the fingers to ``opening`` for ``duration`` seconds; with ``until_still``, stop sooner once
        the fingers and every object they touch have been still for a few steps."""
        self.opening = opening
        still = 0
        for k in range(max(1, int(duration / self.dt))):
            self.g.hold(self.pos, self.yaw, opening, finger_force)
            self.step()
            if until_still and k >= 5:
                still = still + 1 if self.g.fingers_still() else 0
                if still >= 3:
                    break

    def go_home(self):
        self.teleport(HOME, 0.0, self.g.cfg.max_opening)


def free_height(cfg: PrimitiveConfig, top: float | None) -> float:
    """Where the hand moves freely: ``clearance`` above the tallest object (``top``), at most the approach height."""
    if top is None or not np.isfinite(top):
        return cfg.approach_height
    return float(min(cfg.approach_height, max(top, 0.0) + cfg.clearance))


def _descend(mover: Mover, start: np.ndarray, over: float, yaw: float, opening: float, bodies) -> bool:
    """Teleport above ``start`` at ``over`` and descend to it, stopping on an obstacle.

    Given the objects (``bodies``) and an ``approach_buffer``, the steps of the descent through free space are
    skipped: the hand is placed where, and moving as, the full descent would have it on the last such step
    (``Gripper.descending``), and the descent goes on from there with the same commands."""
    cfg = mover.cfg
    top = max(over, start[2])
    mover.teleport([start[0], start[1], top], yaw, opening)
    if bodies is None or cfg.approach_buffer is None or top - start[2] < 1e-6:
        return mover.move(start, cfg.descend_speed, stop_when_blocked=True)
    n = mover.steps_to(start, cfg.descend_speed)
    delta = (top - start[2]) / n
    skipped = min(n - 1, int((top - mover.free_start(start, top, cfg.approach_buffer)) / delta))
    if skipped > 0:
        command = np.array([start[0], start[1], top - delta * skipped])
        mover.g.descending(command, yaw, opening, delta, skipped, mover.dt)
        mover.pos = command
    return mover.move(start, cfg.descend_speed, stop_when_blocked=True, steps=n - skipped)


def push(mover: Mover, position, theta: float, surface_height: float, top: float | None = None,
         bodies: list[int] | None = None) -> PrimitiveOutcome:
    """Closed fingers placed just above the local surface, moved 0.10 m along theta.

    The hand comes down from, and goes back up to, :func:`free_height` above the clutter (``top``: the
    highest point of any object; None means the full approach height). Given the objects (``bodies``),
    the hand skips the free part of the descent and lifts only until clear of them
    (``approach_buffer``, ``release_gap``)."""
    cfg = mover.cfg
    over = free_height(cfg, top)
    direction = np.array([math.cos(theta), math.sin(theta), 0.0])
    z = max(surface_height + cfg.push_clearance, cfg.min_push_height)
    start = np.array([position[0], position[1], z])
    end = start + direction * cfg.push_length
    steps0 = mover.steps
    # the hand's broad side (its y axis) faces the push direction
    blocked = _descend(mover, start, over, theta + math.pi / 2, 0.0, bodies)
    actual_start = mover.pos.copy()
    mover.move(np.array([end[0], end[1], mover.pos[2]]), cfg.push_speed)
    clear = (bodies, cfg.release_gap) if bodies is not None and cfg.release_gap is not None else None
    mover.move(np.array([mover.pos[0], mover.pos[1], max(over, mover.pos[2])]), cfg.lift_speed, until_clear=clear)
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
    blocked = _descend(mover, start, over, theta, g.cfg.max_opening,
                       bodies if cfg.approach_buffer is not None else None)
    reached = mover.pos.copy()
    mover.set_opening(0.0, cfg.close_time, until_still=cfg.close_until_still)
    lift_to = min(cfg.approach_height, max(over, reached[2] + cfg.lift))
    mover.move(np.array([reached[0], reached[1], lift_to]), cfg.lift_speed, until_free=cfg.free_lift)
    if mover.left_free:             # empty-handed and touching nothing: the rest of the lift is travel
        mover.teleport([reached[0], reached[1], lift_to], mover.yaw, mover.opening)
        held = None
    else:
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
