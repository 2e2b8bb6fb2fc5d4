"""The run report: tracking errors, torques and link statistics per motion and per program.

Tracking error ``e = q_ref − q`` per joint (reported in degrees) and at the tool
``‖p(q_ref) − p(q)‖`` with ``p`` the tool centre point of ``robot.fkine`` (reported in mm);
for each, the maximum and the RMS ``√(mean e²)`` over the samples. All arrays are
vectorised over the samples (at most one batched ``fkine`` per stretch: the reference
poses usually come with the trajectory).
"""

from __future__ import annotations

import math

import numpy as np


def tool_error(robot, q_ref: np.ndarray, q: np.ndarray, p_ref=None) -> np.ndarray:
    """Tool-point distance between reference and actual, m, ``(m,)`` for ``(m, n)`` inputs.

    ``p_ref (m, 3)``: the reference tool positions if known (else ``fkine(q_ref)``).
    """
    if len(q) == 0:
        return np.zeros(0)
    if p_ref is None:
        p_ref = np.asarray(robot.fkine(q_ref)).reshape(-1, 4, 4)[:, :3, 3]
    p = np.asarray(robot.fkine(q)).reshape(-1, 4, 4)[:, :3, 3]
    return np.linalg.norm(p_ref - p, axis=1)


def _r(x, nd=4):
    return [round(float(v), nd) for v in np.asarray(x).reshape(-1)]


def stretch_stats(n: int, e: np.ndarray, et: np.ndarray, tau: np.ndarray,
                  saturated: np.ndarray) -> dict:
    """Error and torque statistics of ``m`` samples (JSON-able, rounded).

    Parameters
    ----------
    n : int
        Joints.
    e : (m, n) array
        Joint errors ``q_ref − q``, rad.
    et : (m,) array
        Tool errors, m.
    tau : (m, n) array
        Applied torques, N·m.
    saturated : (m, n) bool array
    """
    m = 0 if e is None else len(e)
    if m == 0:
        z = [0.0] * n
        return {"samples": 0, "max_error_deg": z, "rms_error_deg": z, "max_tool_error_mm": 0.0,
                "rms_tool_error_mm": 0.0, "peak_torque_Nm": z, "saturated_samples": [0] * n}
    e = np.degrees(e)
    et = et * 1000.0
    return {"samples": int(m),
            "max_error_deg": _r(np.max(np.abs(e), axis=0)),
            "rms_error_deg": _r(np.sqrt(np.mean(e * e, axis=0))),
            "max_tool_error_mm": round(float(et.max()), 4),
            "rms_tool_error_mm": round(float(np.sqrt(np.mean(et * et))), 4),
            "peak_torque_Nm": _r(np.max(np.abs(tau), axis=0), 3),
            "saturated_samples": [int(v) for v in np.sum(saturated, axis=0)]}


#: An actual joint counts as past its position limit beyond this, rad (0.01°, the printed
#: precision: the servo's own overshoot of a target on a limit is far below it).
ACTUAL_POS_TOL = math.radians(0.01)
#: An actual joint counts as over its speed limit beyond this fraction of it (1 %: tracking
#: noise around a reference at the limit stays well below it).
ACTUAL_SPEED_RTOL = 0.01


def limit_stats(robot, q_prev: np.ndarray, q: np.ndarray, saturated: np.ndarray,
                dt: float) -> dict:
    """Limit violations and torque saturation of the robot's actual motion.

    Parameters
    ----------
    q_prev : (n,) array
        Actual position before the first sample.
    q : (m, n) array
        Actual positions, one per servo period ``dt``.
    saturated : (m, n) bool array
        Joints at their torque limit.

    Returns
    -------
    dict
        ``limit_violations``: samples with a joint past its position limit (by more than
        :data:`ACTUAL_POS_TOL`) or faster than its speed limit (by more than
        :data:`ACTUAL_SPEED_RTOL`), in the robot's limit coordinates; ``torque_saturated_s``:
        time with any joint at its torque limit, s.
    """
    from ..motion.check import limit_rates
    if len(q) == 0:
        return {"limit_violations": 0, "torque_saturated_s": 0.0}
    L = np.asarray(robot.limit_coords(q), dtype=np.float64).reshape(q.shape)
    lo, hi = robot.qlim
    past = (L < lo - ACTUAL_POS_TOL) | (L > hi + ACTUAL_POS_TOL)
    steps = np.diff(np.vstack([np.reshape(q_prev, (1, -1)), q]), axis=0)
    fast = np.abs(limit_rates(robot, steps)) / dt > robot.qd_max * (1.0 + ACTUAL_SPEED_RTOL)
    return {"limit_violations": int(np.count_nonzero((past | fast).any(axis=1))),
            "torque_saturated_s": round(float(np.count_nonzero(saturated.any(axis=1))) * dt, 6)}
