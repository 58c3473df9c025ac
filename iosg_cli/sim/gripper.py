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


class Gripper:
    """Joint-level control of the floating hand in one pybullet client."""

    def __init__(self, client, cfg: HandConfig, cache_dir: Path):
        self.p = client
        self.cfg = cfg
        self.body = client.loadURDF(str(hand_urdf_file(cfg, cache_dir)), useFixedBase=True,
                                    flags=client.URDF_USE_SELF_COLLISION_EXCLUDE_ALL_PARENTS)
        for link in (FINGER_L, FINGER_R):
            client.changeDynamics(self.body, link, lateralFriction=cfg.finger_friction,
                                  spinningFriction=0.002, frictionAnchor=True)
        for link in range(-1, 6):
            client.changeDynamics(self.body, link, linearDamping=0.0, angularDamping=0.0)
        self.teleport(HOME, 0.0, cfg.max_opening)

    # ------------------------------------------------------------ state
    def tcp(self) -> np.ndarray:
        states = self.p.getJointStates(self.body, [JOINT_X, JOINT_Y, JOINT_Z])
        return np.array([s[0] for s in states])

    def opening(self) -> float:
        return float(sum(s[0] for s in self.p.getJointStates(self.body, [FINGER_L, FINGER_R])))

    def finger_links(self) -> tuple[int, int]:
        return FINGER_L, FINGER_R

    # ------------------------------------------------------------ commands
    def teleport(self, pos, yaw: float, opening: float) -> None:
        """Place the hand instantly (only where nothing can be hit)."""
        q = [pos[0], pos[1], pos[2], yaw, opening / 2, opening / 2]
        for joint, value in enumerate(q):
            self.p.resetJointState(self.body, joint, value, 0.0)
        self.hold(pos, yaw, opening)

    def hold(self, pos, yaw: float, opening: float | None = None, finger_force: float | None = None) -> None:
        """Command joint targets for the next simulation step."""
        cfg = self.cfg
        self.p.setJointMotorControlArray(
            self.body, [JOINT_X, JOINT_Y, JOINT_Z, JOINT_YAW], self.p.POSITION_CONTROL,
            targetPositions=[pos[0], pos[1], pos[2], yaw],
            forces=[cfg.base_force, cfg.base_force, cfg.lift_force, cfg.yaw_force],
            positionGains=[0.3] * 4, velocityGains=[1.0] * 4)
        if opening is not None:
            force = cfg.finger_force if finger_force is None else finger_force
            self.p.setJointMotorControlArray(
                self.body, [FINGER_L, FINGER_R], self.p.POSITION_CONTROL,
                targetPositions=[opening / 2, opening / 2], forces=[force, force],
                positionGains=[0.2, 0.2], velocityGains=[1.0, 1.0])
