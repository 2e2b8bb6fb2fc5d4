"""The run report: tracking errors, torques and link statistics per motion and per program.

Tracking error ``e = q_ref − q`` per joint (reported in degrees) and at the tool
``‖p(q_ref) − p(q)‖`` with ``p`` the tool centre point of ``robot.fkine`` (reported in mm);
for each, the maximum and the RMS ``√(mean e²)`` over the samples. All arrays are
vectorised over the samples (at most one batched ``fkine`` per stretch: the reference
poses usually come with the trajectory).
"""

from __future__ import annotations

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
