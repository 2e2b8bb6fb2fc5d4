"""The last check before the servos: every setpoint step within the joint speed limits and
every setpoint within the joint position limits, whatever the trajectory's origin (cache,
server, fallback). docs/control.md ("Setpoint guard") states the rule.

A trajectory the check passed always passes here: its samples lie on a motion whose speed
never exceeds the limit, so no step between samples can (mean value theorem, in the linear
limit coordinates). The guard therefore only ever refuses data that did not come from a
checked motion.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import MotionRefused
from ..motion.check import POS_TOL, limit_rates

__all__ = ["guard_setpoints", "STEP_RTOL"]

#: Relative tolerance of a setpoint step against ``qd_max·dt`` (float noise only).
STEP_RTOL = 1e-6


def guard_setpoints(robot, q_from: np.ndarray, q: np.ndarray, dt: float) -> None:
    """Refuse setpoints the servo must not be given.

    Parameters
    ----------
    robot : Robot
    q_from : (n,) array
        The reference the servo holds now (the step to ``q[0]`` is checked too).
    q : (m, n) array
        Setpoints, one per servo period ``dt`` (the last one is then held).
    dt : float
        Servo period, s.

    Raises
    ------
    MotionRefused
        ``kind="position"`` for a setpoint outside ``robot.qlim`` (limit coordinates),
        ``kind="velocity"`` for a step ``|Δ(limit coords)| > qd_max·dt``; ``time`` is the
        setpoint's time from the motion's start, ``joint`` its name.
    """
    q = np.asarray(q, dtype=np.float64)
    n = q.shape[1]
    L = np.asarray(robot.limit_coords(q), dtype=np.float64).reshape(q.shape)
    lo, hi = robot.qlim
    out = (L < lo - POS_TOL) | (L > hi + POS_TOL)
    if out.any():
        i, j = (int(v) for v in np.argwhere(out)[0])
        lim = lo[j] if L[i, j] < lo[j] else hi[j]
        raise MotionRefused(
            f"setpoint guard: setpoint {i} of joint '{robot.names[j]}' "
            f"({math.degrees(L[i, j]):.6g} deg) lies outside its limit "
            f"{math.degrees(lim):.2f} deg; nothing was sent to the servos, the robot holds",
            kind="position", time=i * dt, joint=robot.names[j], value=float(L[i, j]),
            limit=float(lim))
    steps = np.diff(np.vstack([np.asarray(q_from, dtype=np.float64).reshape(1, n), q]), axis=0)
    rate = np.abs(limit_rates(robot, steps)) / dt
    vmax = np.asarray(robot.qd_max, dtype=np.float64)
    over = rate > vmax * (1.0 + STEP_RTOL)
    if over.any():
        i, j = (int(v) for v in np.argwhere(over)[0])
        raise MotionRefused(
            f"setpoint guard: joint '{robot.names[j]}' would step "
            f"{math.degrees(rate[i, j] * dt):.4g} deg in one servo period at setpoint {i} "
            f"({math.degrees(rate[i, j]):.1f} deg/s against the limit "
            f"{math.degrees(vmax[j]):.2f} deg/s); nothing was sent to the servos, the robot "
            f"holds", kind="velocity", time=i * dt, joint=robot.names[j],
            value=float(rate[i, j]), limit=float(vmax[j]))
