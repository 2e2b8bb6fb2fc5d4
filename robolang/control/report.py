"""The run report: tracking errors, torques and link statistics per motion and per program.

Tracking error ``e = q_ref − q`` per joint (reported in degrees) and at the tool
``‖p(q_ref) − p(q)‖`` with ``p`` the tool centre point of ``robot.fkine`` (reported in mm);
for each, the maximum and the RMS ``√(mean e²)`` over the samples. All arrays are
vectorised over the samples (one batched ``fkine`` per stretch).
"""

from __future__ import annotations

import numpy as np


def tool_error(robot, q_ref: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Tool-point distance between reference and actual, m, ``(m,)`` for ``(m, n)`` inputs."""
    if len(q) == 0:
        return np.zeros(0)
    p_ref = np.asarray(robot.fkine(q_ref)).reshape(-1, 4, 4)[:, :3, 3]
    p = np.asarray(robot.fkine(q)).reshape(-1, 4, 4)[:, :3, 3]
    return np.linalg.norm(p_ref - p, axis=1)


def _r(x, nd=4):
    return [round(float(v), nd) for v in np.asarray(x).reshape(-1)]


def stretch_stats(robot, q_ref, q, tau, saturated) -> dict:
    """Error and torque statistics of ``m`` samples (JSON-able, rounded)."""
    m = 0 if q is None else len(q)
    if m == 0:
        n = robot.n
        z = [0.0] * n
        return {"samples": 0, "max_error_deg": z, "rms_error_deg": z, "max_tool_error_mm": 0.0,
                "rms_tool_error_mm": 0.0, "peak_torque_Nm": z, "saturated_samples": [0] * n}
    e = np.degrees(q_ref - q)
    et = tool_error(robot, q_ref, q) * 1000.0
    return {"samples": int(m),
            "max_error_deg": _r(np.max(np.abs(e), axis=0)),
            "rms_error_deg": _r(np.sqrt(np.mean(e * e, axis=0))),
            "max_tool_error_mm": round(float(et.max()), 4),
            "rms_tool_error_mm": round(float(np.sqrt(np.mean(et * et))), 4),
            "peak_torque_Nm": _r(np.max(np.abs(tau), axis=0), 3),
            "saturated_samples": [int(v) for v in np.sum(saturated, axis=0)]}


def program_stats(robot, q_ref, q, tau, saturated) -> dict:
    """The same statistics over every motion sample of a program."""
    return stretch_stats(robot, q_ref, q, tau, saturated)
