"""Bringing a freshly placed scene to rest gently, and judging whether the result can be trusted.

Scenes saved by other simulators put objects exactly in contact or 1-3 mm into
each other (their collision margins differ), and generated cases overlap more.
Left to the solver, overlaps are pushed apart at speeds that grow with their
depth: objects slide, tumble or are flung away. ``separate`` resolves them first
by shifting objects (no velocities involved): objects that stand on the table
are only shifted sideways (and lifted off the table), objects above others
along the contact normal. Free dynamics then start without interpenetration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SettleConfig:
    """How a loaded scene is separated, and the limits beyond which its settle is not trusted."""

    separate: bool = True
    passes: int = 200                   # separation passes at most
    step: float = 0.002                 # metres an object is shifted per pass at most
    tolerance: float = 0.0005           # interpenetration left to the solver (resting contacts)
    on_table: float = 0.004             # an object whose lowest point is this close to the table stands on it
    max_displacement: float = 0.05      # an object moving farther sideways while settling invalidates the load
    max_lost: int = 2                   # objects that may leave the workspace while settling,
    max_lost_fraction: float = 0.1      # or this fraction of them, whichever allows more

    def lost_limit(self, n_objects: int) -> int:
        """How many objects may leave the workspace while a scene of ``n_objects`` settles."""
        return max(self.max_lost, int(math.floor(self.max_lost_fraction * n_objects)))


@dataclass
class Separation:
    """What ``separate`` found and did."""

    passes: int = 0
    deepest: float = 0.0                       # deepest interpenetration at the start (m, of the true shapes)
    pair: tuple[int, int] | None = None        # the bodies of that contact (the table or hand when not objects)
    remaining: float = 0.0                     # deepest left after the passes (m, of the padded shapes)
    shifted: float = 0.0                       # the longest total shift of one object (m)
    gave_up: bool = False                      # stopped: resolving the overlaps would move an object too far


def _penetrations(client, movable: set[int], tolerance: float) -> list[tuple[int, int, np.ndarray, float]]:
    """(body a, body b, normal from b to a, depth) of every contact deeper than ``tolerance`` involving an object."""
    client.performCollisionDetection()
    deepest: dict[tuple[int, int], tuple[np.ndarray, float]] = {}
    for c in client.getContactPoints():
        a, b, depth = c[1], c[2], -c[8]
        if depth <= tolerance or a == b or (a not in movable and b not in movable):
            continue
        if (a, b) not in deepest or depth > deepest[(a, b)][1]:
            deepest[(a, b)] = (np.array(c[7], dtype=float), depth)
    return [(a, b, n, d) for (a, b), (n, d) in sorted(deepest.items())]


def _sideways(normal: np.ndarray, pa, pb, a: int, b: int) -> np.ndarray:
    """A horizontal unit direction pushing a away from b."""
    h = np.array([normal[0], normal[1], 0.0])
    if np.linalg.norm(h) < 0.3:            # a vertical normal between two standing objects: use their centres
        h = np.array([pa[0] - pb[0], pa[1] - pb[1], 0.0])
    if np.linalg.norm(h) < 1e-6:           # same centre: a fixed direction per pair
        ang = 2.39996 * (7 * min(a, b) + max(a, b))
        h = np.array([math.cos(ang), math.sin(ang), 0.0]) * (1.0 if a < b else -1.0)
    return h / np.linalg.norm(h)


def separate(client, objects: set[int], config: SettleConfig, margin: float = 0.0) -> Separation:
    """Shift ``objects`` until no two interpenetrate (nor the table) by more than the tolerance.

    Bullet measures depths between shapes padded by their collision ``margin`` (the objects'; the
    table's box has none outside): the separation works on those, ``deepest`` is of the true shapes.

    Gives up (leaving the rest to the solver) once an object would be shifted farther than
    ``config.max_displacement``: such a scene is not slightly overlapping, and its load is invalid anyway.
    """
    movable = set(objects)
    result = Separation()
    total: dict[int, np.ndarray] = {}
    for k in range(config.passes):
        contacts = _penetrations(client, movable, config.tolerance)
        if k == 0 and contacts:
            a, b, _, d = max(contacts, key=lambda c: c[3] - margin * ((c[0] in movable) + (c[1] in movable)))
            true_depth = d - margin * ((a in movable) + (b in movable))
            if true_depth > 0:
                result.deepest, result.pair = true_depth, (a, b)
        result.remaining = max((c[3] for c in contacts), default=0.0)
        if not contacts:
            break
        if result.shifted > config.max_displacement:
            result.gave_up = True
            break
        result.passes = k + 1
        involved = {a for a, b, _, _ in contacts if a in movable} | {b for a, b, _, _ in contacts if b in movable}
        poses = {body: client.getBasePositionAndOrientation(body) for body in involved}
        standing = {body for body in involved if client.getAABB(body, -1)[0][2] <= config.on_table}
        pushes: dict[int, list[np.ndarray]] = {}
        for a, b, n, depth in contacts:
            amount = min(depth, config.step)
            ma, mb = a in movable, b in movable
            if ma and mb:
                if a in standing and b in standing:
                    da = _sideways(n, poses[a][0], poses[b][0], a, b)
                    db = -da
                else:
                    da, db = n, -n
                pushes.setdefault(a, []).append(da * amount / 2)
                pushes.setdefault(b, []).append(db * amount / 2)
            elif ma:
                pushes.setdefault(a, []).append(n * amount)
            else:
                pushes.setdefault(b, []).append(-n * amount)
        for body, vectors in pushes.items():
            v = np.array(vectors)
            delta = v.clip(min=0).max(axis=0) + v.clip(max=0).min(axis=0)
            if body in standing:
                delta[2] = max(delta[2], 0.0)       # the table holds it: never push it down
            pos, quat = poses[body]
            client.resetBasePositionAndOrientation(body, (np.array(pos) + delta).tolist(), quat)
            total[body] = total.get(body, np.zeros(3)) + delta
            result.shifted = max(result.shifted, float(np.linalg.norm(total[body])))
    else:
        result.remaining = max((c[3] for c in _penetrations(client, movable, config.tolerance)), default=0.0)
    return result


__all__ = ["SettleConfig", "Separation", "separate"]
