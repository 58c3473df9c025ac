"""A floating parallel-jaw gripper shaped like a Franka Panda hand.

The hand rides on three prismatic joints (x, y, z) and a revolute yaw joint
from a fixed world base, so the tool centre point (TCP: the centre between the
fingertips) is exactly the joint position. The jaw closes along the hand's
local x axis: at yaw theta the closing direction is (cos theta, sin theta).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from iosg_cli.fileio import atomic_write_text
from iosg_cli.sim.client import fast_call


@dataclass(frozen=True)
class HandConfig:
    max_opening: float = 0.08        # metres between the finger pads
    finger_length: float = 0.054
    finger_width: float = 0.02       # along the hand's y axis
    finger_thickness: float = 0.012  # along the closing (x) axis
    palm_size: tuple[float, float, float] = (0.20, 0.06, 0.06)
    finger_force: float = 30.0       # N per finger when closing
    finger_friction: float = 1.2
    base_force: float = 400.0        # N on x / y joints
    lift_force: float = 120.0        # N on the z joint (limits how hard it presses)
    yaw_force: float = 50.0


HOME = (0.0, 0.6, 0.55)   # out of the camera's view

JOINT_X, JOINT_Y, JOINT_Z, JOINT_YAW, FINGER_L, FINGER_R = range(6)


def _box(name: str, size, xyz, mass: float, rgba: str, collide: bool = True) -> str:
    sx, sy, sz = size
    ox, oy, oz = xyz
    geom = f'<geometry><box size="{sx} {sy} {sz}"/></geometry>'
    coll = f'<collision><origin xyz="{ox} {oy} {oz}"/>{geom}</collision>' if collide else ""
    return (f'<link name="{name}"><inertial><origin xyz="{ox} {oy} {oz}"/><mass value="{mass}"/>'
            f'<inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>'
            f'<visual><origin xyz="{ox} {oy} {oz}"/>{geom}<material name="{name}_m"><color rgba="{rgba}"/></material></visual>'
            f'{coll}</link>')


def _empty(name: str, mass: float = 0.1) -> str:
    return (f'<link name="{name}"><inertial><mass value="{mass}"/>'
            f'<inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial></link>')


def _joint(name, kind, parent, child, axis, lower, upper, xyz=(0, 0, 0)) -> str:
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz[0]} {xyz[1]} {xyz[2]}"/><axis xyz="{axis[0]} {axis[1]} {axis[2]}"/>'
            f'<limit lower="{lower}" upper="{upper}" effort="1000" velocity="10"/></joint>')


def hand_urdf(cfg: HandConfig) -> str:
    px, py, pz = cfg.palm_size
    fl, fw, ft = cfg.finger_length, cfg.finger_width, cfg.finger_thickness
    parts = [
        '<?xml version="1.0"?><robot name="iosg_panda_hand">',
        _empty("world", 0.0), _empty("carriage_x"), _empty("carriage_y"), _empty("carriage_z"),
        _box("hand", (px, py, pz), (0, 0, fl + pz / 2), 0.6, "0.92 0.92 0.92 1"),
        _box("finger_left", (ft, fw, fl), (-ft / 2, 0, fl / 2), 0.05, "0.25 0.25 0.25 1"),
        _box("finger_right", (ft, fw, fl), (ft / 2, 0, fl / 2), 0.05, "0.25 0.25 0.25 1"),
        _joint("x", "prismatic", "world", "carriage_x", (1, 0, 0), -2, 2),
        _joint("y", "prismatic", "carriage_x", "carriage_y", (0, 1, 0), -2, 2),
        _joint("z", "prismatic", "carriage_y", "carriage_z", (0, 0, 1), -0.2, 2),
        _joint("yaw", "revolute", "carriage_z", "hand", (0, 0, 1), -12.6, 12.6),
        _joint("finger_left", "prismatic", "hand", "finger_left", (-1, 0, 0), 0, cfg.max_opening / 2),
        _joint("finger_right", "prismatic", "hand", "finger_right", (1, 0, 0), 0, cfg.max_opening / 2),
        "</robot>",
    ]
    return "\n".join(parts)


def hand_urdf_file(cfg: HandConfig, cache_dir: Path) -> Path:
    import hashlib

    text = hand_urdf(cfg)
    path = Path(cache_dir) / "gripper" / f"panda_hand_{hashlib.sha1(text.encode()).hexdigest()[:12]}.urdf"
    if not path.exists():
        atomic_write_text(path, text)
    return path


def descent_response(cfg: HandConfig, time_step: float, cache_dir: Path, steps: int = 80) -> np.ndarray:
    """(steps, 2): how far the z joint lags behind its command and how fast it moves after each of the first
    ``steps`` steps of a descent from rest commanded 1 m lower every step; the last row is the steady state.

    Simulated once (per hand and time step) with the hand alone: touching nothing, its motion does not depend on
    the scene, and it is linear in the commanded speed (and independent of the solver settings and of the
    fingers), so a descent commanded ``d`` lower per step is at ``d`` times these after k steps.
    """
    from iosg_cli.sim.client import direct_client

    client = direct_client()
    try:
        client.setGravity(0, 0, -9.81)
        client.setPhysicsEngineParameter(fixedTimeStep=time_step)
        hand = Gripper(client, cfg, cache_dir)
        delta, top = 0.001, 1.0
        hand.teleport([0.0, 0.0, top], 0.0, cfg.max_opening)
        rows = []
        for k in range(1, steps + 1):
            command = top - delta * k
            hand.hold([0.0, 0.0, command], 0.0, cfg.max_opening)
            client.stepSimulation()
            z, v = client.getJointState(hand.body, JOINT_Z)[:2]
            rows.append(((z - command) / delta, v / delta))
    finally:
        client.disconnect()
    return np.array(rows)


class Gripper:
    """Joint-level control of the floating hand in one pybullet client."""

    def __init__(self, client, cfg: HandConfig, cache_dir: Path):
        self.p = client
        self.cfg = cfg
        self.cache_dir = Path(cache_dir)
        self._descent: tuple[float, np.ndarray] | None = None     # (time step, descent_response)
        self.body = client.loadURDF(str(hand_urdf_file(cfg, cache_dir)), useFixedBase=True,
                                    flags=client.URDF_USE_SELF_COLLISION_EXCLUDE_ALL_PARENTS)
        for link in (FINGER_L, FINGER_R):
            client.changeDynamics(self.body, link, lateralFriction=cfg.finger_friction,
                                  spinningFriction=0.002, frictionAnchor=True)
        for link in range(-1, 6):
            client.changeDynamics(self.body, link, linearDamping=0.0, angularDamping=0.0)
        # called at every step of a motion
        self._motors, self._states = fast_call(client, "setJointMotorControlArray"), fast_call(client, "getJointStates")
        self._position_control = client.POSITION_CONTROL
        self.teleport(HOME, 0.0, cfg.max_opening)

    # ------------------------------------------------------------ state
    def tcp(self) -> np.ndarray:
        states = self._states(self.body, [JOINT_X, JOINT_Y, JOINT_Z])
        return np.array([s[0] for s in states])

    def opening(self) -> float:
        return float(sum(s[0] for s in self._states(self.body, [FINGER_L, FINGER_R])))

    def finger_links(self) -> tuple[int, int]:
        return FINGER_L, FINGER_R

    def underside(self, yaw: float, opening: float, spacing: float = 0.0075) -> np.ndarray:
        """Points (n, 3) on the downward faces of the palm and fingers, relative to the TCP, at ``yaw`` and
        ``opening``, at most ``spacing`` apart: where rays cast down find what the hand would come down on."""
        cfg = self.cfg
        px, py, _ = cfg.palm_size
        ft, fw, fl = cfg.finger_thickness, cfg.finger_width, cfg.finger_length

        def grid(x0, x1, y0, y1, z):
            xs = np.linspace(x0, x1, max(2, int(np.ceil((x1 - x0) / spacing)) + 1))
            ys = np.linspace(y0, y1, max(2, int(np.ceil((y1 - y0) / spacing)) + 1))
            gx, gy = np.meshgrid(xs, ys)
            return np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, z)])

        half = opening / 2
        pts = np.concatenate([grid(-px / 2, px / 2, -py / 2, py / 2, fl),
                              grid(-half - ft, -half, -fw / 2, fw / 2, 0.0),
                              grid(half, half + ft, -fw / 2, fw / 2, 0.0)])
        c, s = np.cos(yaw), np.sin(yaw)
        return np.column_stack([c * pts[:, 0] - s * pts[:, 1], s * pts[:, 0] + c * pts[:, 1], pts[:, 2]])

    def fingers_still(self, speed: float = 0.002, object_speed: float = 0.005, object_spin: float = 0.2,
                      closed: float = 0.001) -> bool:
        """The fingers are closed to ``closed`` (m) or move slower than ``speed`` (m/s), and every object they
        touch is (nearly) at rest."""
        states = self._states(self.body, [FINGER_L, FINGER_R])
        if sum(s[0] for s in states) > closed and any(abs(s[1]) > speed for s in states):
            return False
        touched = {c[2] for link in (FINGER_L, FINGER_R) for c in self.p.getContactPoints(bodyA=self.body, linkIndexA=link)}
        for body in touched - {self.body}:
            lin, ang = self.p.getBaseVelocity(body)
            if np.linalg.norm(lin) > object_speed or np.linalg.norm(ang) > object_spin:
                return False
        return True

    # ------------------------------------------------------------ commands
    def teleport(self, pos, yaw: float, opening: float) -> None:
        """Place the hand instantly (only where nothing can be hit)."""
        q = [pos[0], pos[1], pos[2], yaw, opening / 2, opening / 2]
        for joint, value in enumerate(q):
            self.p.resetJointState(self.body, joint, value, 0.0)
        self.hold(pos, yaw, opening)

    def descending(self, pos, yaw: float, opening: float, delta: float, steps: int, time_step: float) -> None:
        """Place the hand as a descent from rest commanded ``delta`` (m) lower every step is after ``steps``
        steps through free space, ``pos`` being its command then (``descent_response``)."""
        self.teleport(pos, yaw, opening)
        if self._descent is None or self._descent[0] != time_step:     # simulated once per hand
            self._descent = (time_step, descent_response(self.cfg, time_step, self.cache_dir))
        response = self._descent[1]
        lag, velocity = response[min(steps, len(response)) - 1] * delta
        self.p.resetJointState(self.body, JOINT_Z, pos[2] + lag, velocity)

    def hold(self, pos, yaw: float, opening: float | None = None, finger_force: float | None = None) -> None:
        """Command joint targets for the next simulation step."""
        cfg = self.cfg
        self._motors(
            self.body, [JOINT_X, JOINT_Y, JOINT_Z, JOINT_YAW], self._position_control,
            targetPositions=[pos[0], pos[1], pos[2], yaw],
            forces=[cfg.base_force, cfg.base_force, cfg.lift_force, cfg.yaw_force],
            positionGains=[0.3] * 4, velocityGains=[1.0] * 4)
        if opening is not None:
            force = cfg.finger_force if finger_force is None else finger_force
            self._motors(
                self.body, [FINGER_L, FINGER_R], self._position_control,
                targetPositions=[opening / 2, opening / 2], forces=[force, force],
                positionGains=[0.2, 0.2], velocityGains=[1.0, 1.0])
