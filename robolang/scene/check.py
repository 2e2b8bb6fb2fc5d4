"""Checking a sampled motion against a scene: the first contact, without tunnelling.

Between two samples the joints move along the straight joint-space segment (the
setpoints the servos get). A change ``Δ`` of the model configuration moves no
point of a shape by more than ``weight @ |Δ|`` relative to another shape
(:class:`~robolang.scene.collision.PairGroup`), and a signed distance changes
by at most that much. So from a configuration where a group's nearest pair is
``d`` away (``d`` above the margin), the motion can go on until the group's
cumulative travel bound has grown by ``d − margin`` without any of its pairs
coming inside the margin; the check jumps there and measures again
(conservative advancement, docs/scene.md). Near a contact the jump is at least
``tolerance``: a violation shallower than ``tolerance`` (1 mm) can be missed,
none deeper — so a 2 mm wall cannot be tunnelled through, however fast the motion.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError, MotionRefused
from .collision import World

__all__ = ["Collision", "CollisionRefused", "check_trajectory", "first_collision"]

#: Deepest violation (m) the check may miss between two of its measurements.
TOLERANCE = 1e-3

#: Most steps (of ``tolerance`` travel each) searched for a contact's deepest penetration.
_DEPTH_STEPS = 2000


@dataclass(frozen=True)
class Collision:
    """The first violation along a motion.

    Attributes
    ----------
    time : float
        Time (s) of the first configuration found in violation.
    link : str
        The robot link.
    other : str
        The obstacle as written (``FLOOR`` for the floor) or, for a self-collision,
        the other link.
    self_collision : bool
    distance : float
        Signed distance (m) at ``time``; negative is a penetration.
    depth : float
        Deepest penetration (m, ≥ 0) of that pair during the contact that starts at
        ``time`` (0 when the pair only comes inside the clearance).
    clearance : float
        The clearance (m) that applied (0 for a self-collision).
    """

    time: float
    link: str
    other: str
    self_collision: bool
    distance: float
    depth: float
    clearance: float

    def message(self, *, with_time: bool = True) -> str:
        """``link 'upper arm' hits WALL at t = 1.210 s (penetration 23 mm)`` and the like
        (without ``at t = …`` when ``with_time`` is false)."""
        other = f"link '{self.other}'" if self.self_collision else self.other
        at = f" at t = {self.time:.3f} s" if with_time else ""
        if self.depth > 0 or self.distance < 0:
            return (f"link '{self.link}' hits {other}{at} "
                    f"(penetration {self.depth * 1000:.0f} mm)")
        return (f"link '{self.link}' comes within {self.distance * 1000:.0f} mm of {other}"
                f"{at} (clearance {self.clearance * 1000:.0f} mm)")


class CollisionRefused(MotionRefused):
    """A motion touches an obstacle or the robot itself, or violates the clearance.

    ``kind='collision'``; ``collision`` is the :class:`Collision`; ``time``, ``joint``
    (the link), ``value`` (penetration depth, m) as in :class:`MotionRefused`.
    """

    def __init__(self, collision: Collision):
        super().__init__(collision.message(), kind="collision", time=collision.time,
                         joint=collision.link, value=collision.depth,
                         limit=collision.clearance)
        self.collision = collision


def _samples(q, t, dt):
    try:
        q = np.asarray(q, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError("q must be a numeric (m, n) array") from exc
    if q.ndim != 2 or q.shape[0] < 1:
        raise InputError(f"q must have shape (m, n), got {q.shape}")
    if not np.all(np.isfinite(q)):
        raise InputError("q contains NaN or infinite values")
    if t is None:
        if dt is None or not (float(dt) > 0 and math.isfinite(float(dt))):
            raise InputError(f"dt must be a positive number (s), got {dt!r}")
        t = np.arange(q.shape[0]) * float(dt)
    else:
        t = np.asarray(t, dtype=float)
        if t.shape != (q.shape[0],) or np.any(np.diff(t) < 0):
            raise InputError(f"t must be {q.shape[0]} non-decreasing times")
    return q, t


def first_collision(world: World, q, dt=None, *, t=None, tolerance: float = TOLERANCE
                    ) -> Collision | None:
    """The first time a motion touches an obstacle or itself, or enters the clearance.

    Parameters
    ----------
    world : World
        The robot in its scene (the scene's clearance applies).
    q : array_like, shape (m, n)
        Joint vectors sampled along the motion.
    dt : float, optional
        Sample time (s) when ``t`` is not given.
    t : array_like, shape (m,), optional
        Sample times (s).
    tolerance : float
        Deepest violation (m) that may be missed between measurements.

    Returns
    -------
    Collision or None
        None when the whole motion, between samples too, keeps the clearance from every
        obstacle and no two non-adjacent links touch (up to ``tolerance``).
    """
    q, t = _samples(q, t, dt)
    qm = world.collision.model_q(q)                     # (m, nq)
    m = qm.shape[0]
    dq = np.abs(np.diff(qm, axis=0))                    # (m-1, nq)
    best = (math.inf, None, None)                       # (s, group, pair/distance)
    tol = float(tolerance)
    for g in world.groups:
        travel = np.concatenate([[0.0], np.cumsum(dq @ g.weight)])  # (m,)
        s, c, free = 0.0, 0.0, None
        while s < best[0]:
            d, p = world.group_distance(g, _at(qm, s))
            margin = d - g.margin
            if margin < 0:
                if free is not None:                     # locate the entry by bisection
                    s, p, d = _bisect(world, g, qm, free, s, p, d)
                best = (s, g, (p, d))
                break
            free = s
            if travel[-1] - c <= margin:
                break
            c += max(margin, tol)
            j = int(np.searchsorted(travel, c, side="right"))   # travel[j-1] <= c < travel[j]
            if j >= m:
                s = float(m - 1)
                c = travel[-1]
                continue
            seg = travel[j] - travel[j - 1]
            s = (j - 1) + ((c - travel[j - 1]) / seg if seg > 0 else 0.0)
    s, g, hit = best
    if g is None:
        return None
    p, d = hit
    contact = world.describe(g, p, d)
    i = min(int(s), m - 1)
    time = float(t[i] + (s - i) * (t[i + 1] - t[i])) if i < m - 1 else float(t[-1])
    depth = _deepest(world, g, contact, qm, dq, s, tol) if d < 0 else 0.0
    return Collision(time, contact.link, contact.other, contact.self_collision, d,
                     max(depth, -d, 0.0), g.margin)


def _deepest(world, group, contact, qm, dq, s, tol) -> float:
    """Deepest penetration (m) of the contact's pair from parameter ``s`` on.

    Marches along the motion in steps of ``tol`` of the group's travel bound (the
    penetration changes by at most that much per step) until the pair separates,
    for at most :data:`_DEPTH_STEPS` steps.
    """
    m = qm.shape[0]
    travel = np.concatenate([[0.0], np.cumsum(dq @ group.weight)])
    i = min(int(s), m - 2) if m > 1 else 0
    c0 = travel[i] + (s - i) * (travel[i + 1] - travel[i]) if m > 1 else 0.0
    cs = c0 + tol * np.arange(1, _DEPTH_STEPS + 1)
    cs = cs[cs <= travel[-1]]
    j = np.clip(np.searchsorted(travel, cs, side="right"), 1, m - 1)
    seg = travel[j] - travel[j - 1]
    f = np.where(seg > 0, (cs - travel[j - 1]) / np.where(seg > 0, seg, 1.0), 0.0)
    qs = qm[j - 1] + f[:, None] * (qm[j] - qm[j - 1])           # (K, nq)
    deepest = 0.0
    for x in qs:
        dk = world.pair_distance_model(x, contact)
        if dk >= 0:
            break
        deepest = max(deepest, -dk)
    return deepest


def _at(qm, s: float) -> np.ndarray:
    """Model configuration at parameter ``s`` (sample index, linear in between)."""
    m = qm.shape[0]
    if m == 1:
        return qm[0]
    i = min(int(s), m - 2)
    return qm[i] + (s - i) * (qm[i + 1] - qm[i])


def _bisect(world, group, qm, free: float, hit: float, p: int, d: float):
    """Narrow ``(free, hit]`` down to the first violating parameter (8 halvings)."""
    for _ in range(8):
        mid = 0.5 * (free + hit)
        dm, pm = world.group_distance(group, _at(qm, mid))
        if dm - group.margin < 0:
            hit, p, d = mid, pm, dm
        else:
            free = mid
    return hit, p, d


def check_trajectory(world: World, q, dt=None, *, t=None, tolerance: float = TOLERANCE) -> None:
    """Raise :class:`CollisionRefused` for the first collision of a motion (see
    :func:`first_collision`); return None when it is free."""
    hit = first_collision(world, q, dt, t=t, tolerance=tolerance)
    if hit is not None:
        raise CollisionRefused(hit)
