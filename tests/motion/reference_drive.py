"""Paul's drive transform and the Cartesian via poses as they were written before the
per-entry rewrite (batched Rodrigues and 4×4 products): the previous implementation, kept
only so that the tests can compare the current one with it (docs/performance.md,
"Trajectory engine"). Same arithmetic as before, line for line."""

import numpy as np

from robolang.motion.cartesian import _corner_rates, _smoothstep5
from robolang.motion.drive import drive_params
from robolang.motion.paul import corner_tacc, corner_times, nearest_corner, quartic


def _rodrigues(axis, angle):
    m = angle.shape[0]
    K = np.zeros((m, 3, 3))
    K[:, 0, 1], K[:, 0, 2] = -axis[:, 2], axis[:, 1]
    K[:, 1, 0], K[:, 1, 2] = axis[:, 2], -axis[:, 0]
    K[:, 2, 0], K[:, 2, 1] = -axis[:, 1], axis[:, 0]
    s = np.sin(angle)[:, None, None]
    c = (1.0 - np.cos(angle))[:, None, None]
    return np.eye(3) + s * K + c * (K @ K)


def drive_matrix_reference(p, psi):
    """``drive_matrix(p (m, 5), psi (m,))`` of the previous implementation, (m, 4, 4)."""
    p = np.asarray(p, dtype=np.float64)
    psi = np.asarray(psi, dtype=np.float64)
    m = p.shape[0]
    k = np.stack([-np.sin(psi), np.cos(psi), np.zeros(m)], axis=1)
    Ra = _rodrigues(k, p[:, 3])
    c, s = np.cos(p[:, 4]), np.sin(p[:, 4])
    Ro = np.zeros((m, 3, 3))
    Ro[:, 0, 0], Ro[:, 0, 1], Ro[:, 1, 0], Ro[:, 1, 1], Ro[:, 2, 2] = c, -s, s, c, 1.0
    D = np.zeros((m, 4, 4))
    D[:, :3, :3] = Ra @ Ro
    D[:, :3, 3] = p[:, :3]
    D[:, 3, 3] = 1.0
    return D


def via_poses_reference(poses, times, tacc, t, blends=None):
    """``via_poses`` of the previous implementation, (m, 4, 4)."""
    k = times.size
    tc = corner_tacc(tacc, blends, k)
    s = corner_times(times, tc)
    d = np.diff(s)
    prm = np.array([drive_params(poses[i], poses[i + 1]) for i in range(k)])
    Vin, Vout, psiA, psiC = _corner_rates(poses, prm, d)
    c = nearest_corner(t, s, tc)
    tau = t - s[c]
    ts = tc[c] if isinstance(tc, np.ndarray) else tc
    off, _, _ = quartic(tau, Vin[c], Vout[c], ts)
    h = np.clip((tau + ts) / (2.0 * ts), 0.0, 1.0)
    psi = psiA[c] + (psiC[c] - psiA[c]) * _smoothstep5(h)
    out = poses[c] @ drive_matrix_reference(off, psi)
    out[0], out[-1] = poses[0], poses[-1]
    return out
