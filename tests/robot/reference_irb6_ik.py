"""The IRB-6's closed-form inverse kinematics as it was written before the per-entry
rewrite (batched 3×3/4×4 matrix products, trig of every angle, ``np.unwrap``): the previous
implementation, kept only so that the tests can compare the current one with it
(docs/performance.md, "Trajectory engine"). Same arithmetic as before, line for line; the
pose validation is the robot layer's own (``batch_poses``)."""

import numpy as np

from robolang.errors import UnreachableError
from robolang.robot._arrays import batch_poses, batch_vectors, unbatch
from robolang.robot.dh import rotx, rotz

_H = np.pi / 2


def _where(i, N, single):
    return "the pose" if single else f"pose {i} of {N}"


def _rotate_onto(R, a, b):
    k = np.cross(a, b)
    c = np.einsum("ij,ij->i", a, b)
    K = np.zeros(R.shape)
    K[:, 0, 1], K[:, 0, 2] = -k[:, 2], k[:, 1]
    K[:, 1, 0], K[:, 1, 2] = k[:, 2], -k[:, 0]
    K[:, 2, 0], K[:, 2, 1] = -k[:, 1], k[:, 0]
    s2 = np.einsum("ij,ij->i", k, k)
    with np.errstate(invalid="ignore", divide="ignore"):
        f = np.where(s2 > 1e-30, (1.0 - c) / np.where(s2 > 1e-30, s2, 1.0), 0.5)
    Rab = np.eye(3) + K + (K @ K) * f[:, None, None]
    return Rab @ R


def _project(q1, R, Z, N, single):
    er = np.stack([np.cos(q1), np.sin(q1), np.zeros(N)], axis=1)
    M = np.stack([-np.sin(q1), np.cos(q1), np.zeros(N)], axis=1)
    Zp = Z - np.einsum("ij,ij->i", Z, M)[:, None] * M
    nz = np.linalg.norm(Zp, axis=1)
    if np.any(nz < 1e-9):
        i = int(np.argmax(nz < 1e-9))
        raise UnreachableError(_where(i, N, single) + " has its tool axis perpendicular "
                               "to the arm plane; a 5-axis IRB-6 cannot point it there",
                               index=None if single else i)
    Zp /= nz[:, None]
    return er, Zp, _rotate_onto(R, Z, Zp)


def ikine_reference(robot, T, q0=None):
    """``robot.ikine(T, q0)`` of the previous implementation, for a TCP on the tool axis
    (``robot.tcp_xy == (0, 0)``); ``(5,)`` or ``(N, 5)``."""
    assert robot.tcp_xy == (0.0, 0.0)
    Tb, single = batch_poses(T)
    q0 = robot.home() if q0 is None else batch_vectors(q0, 5, "q0")[0][0]
    l1, l2, l3 = robot.lengths
    N = Tb.shape[0]
    p = Tb[:, :3, 3]
    R = Tb[:, :3, :3]
    Z = R[:, :, 2]
    r_p = np.hypot(p[:, 0], p[:, 1])
    on_axis = r_p < 1e-9
    q1 = np.where(on_axis, q0[0], np.arctan2(p[:, 1], p[:, 0]))
    er, Zp, Rp = _project(q1, R, Z, N, single)
    W = p - robot.tool_length * Zp
    r = np.einsum("ij,ij->i", W, er)
    h = W[:, 2] - l1
    with np.errstate(over="ignore", invalid="ignore"):
        D = (r ** 2 + h ** 2 - l2 ** 2 - l3 ** 2) / (2 * l2 * l3)
    bad = ~(np.abs(D) <= 1 + 1e-12)
    if np.any(bad):
        raise UnreachableError("out of reach", index=None if single else int(np.argmax(bad)))
    q3 = -np.arccos(np.clip(D, -1.0, 1.0))
    q2 = np.arctan2(h, r) - np.arctan2(l3 * np.sin(q3), l2 + l3 * np.cos(q3))
    beta = np.arctan2(Zp[:, 2], np.einsum("ij,ij->i", Zp, er))
    q4 = beta - _H - q2 - q3
    R04 = (rotz(q1) @ rotx(_H) @ rotz(q2 + q3 + q4) @ rotx(-_H))[:, :3, :3]
    R5 = Rp @ rotz(-robot.tool_roll)[:3, :3]
    R45 = np.swapaxes(R04, 1, 2) @ R5
    q5 = np.arctan2(R45[:, 1, 0], R45[:, 0, 0])
    q = np.stack([q1, q2, q3, q4, q5], axis=1)
    path = np.vstack([q0[None], q])
    path = np.unwrap(path, axis=0)
    return unbatch(path[1:], single)
