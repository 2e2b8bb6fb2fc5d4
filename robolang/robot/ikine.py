"""Numerical inverse kinematics for any robot: damped least squares, batched.

The step is Levenberg–Marquardt with Sugihara's error-dependent damping
(T. Sugihara, "Solvability-unconcerned inverse kinematics by the
Levenberg–Marquardt method", IEEE T-RO 27(5), 2011)::

    Δq = (JᵀJ + (½‖e‖² + λ₀)·I)⁻¹ · Jᵀ·e,      e = [p* − p ; log(R*·Rᵀ)]

All unconverged poses of a batch iterate together (one batched solve per
iteration). A batch along a path is warm-started: a few anchor poses are solved
one after the other from ``q0`` (each from the previous solution), the others
start from the linear interpolation of the anchors, and any pose that still
fails is solved again from its converged neighbour.
"""

from __future__ import annotations

import numpy as np

from ..errors import UnreachableError
from ._arrays import batch_poses, batch_vectors
from .dh import rotation_log

#: Anchors solved sequentially along a batch before the batched pass.
N_ANCHORS = 24
#: Random restarts (besides zeros and mid-limits) before a pose is called unreachable.
N_RESTARTS = 3


def pose_error(T_goal: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Twist-like error ``[p* − p ; log(R*·Rᵀ)]`` in the world frame, ``(N, 6)``."""
    dp = T_goal[:, :3, 3] - T[:, :3, 3]
    dR = T_goal[:, :3, :3] @ np.swapaxes(T[:, :3, :3], 1, 2)
    return np.concatenate([dp, rotation_log(dR)], axis=1)


def _iterate(robot, Tg: np.ndarray, q: np.ndarray, *, tol: float, max_iter: int,
             lam0: float = 1e-9) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Run LM iterations on a batch; returns ``(q, converged, error_norm)``."""
    q = q.copy()
    n = robot.n
    active = np.arange(q.shape[0])
    err = np.full(q.shape[0], np.inf)
    for _ in range(max_iter):
        if active.size == 0:
            break
        qa = q[active]
        e = pose_error(Tg[active], robot.fkine(qa))
        en = np.linalg.norm(e, axis=1)
        err[active] = en
        done = en < tol
        active, qa, e, en = active[~done], qa[~done], e[~done], en[~done]
        if active.size == 0:
            break
        J = robot.jacob0(qa)
        Jt = np.swapaxes(J, 1, 2)
        A = Jt @ J + (0.5 * en ** 2 + lam0)[:, None, None] * np.eye(n)
        dq = np.linalg.solve(A, (Jt @ e[:, :, None]))[:, :, 0]
        q[active] = qa + dq
    if active.size:
        e = pose_error(Tg[active], robot.fkine(q[active]))
        err[active] = np.linalg.norm(e, axis=1)
    return q, err < tol, err


def _wrap_near(robot, q: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Shift revolute angles by multiples of 2π to lie nearest ``ref``."""
    rev = robot.sigma == 0
    d = q - ref
    d = np.where(rev, (d + np.pi) % (2 * np.pi) - np.pi, d)
    return ref + d


def _default_q0(robot) -> np.ndarray:
    lo, hi = robot.qlim
    mid = np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi), 0.0)
    return mid if robot.kind == "dh" else np.zeros(robot.n)


def ikine_dls(robot, T, q0=None, *, tol: float = 1e-10, max_iter: int = 200) -> np.ndarray:
    """Inverse kinematics by damped least squares, for any robot.

    Parameters
    ----------
    robot : Robot
    T : array_like, shape (4, 4) or (N, 4, 4)
        Tool poses in the world frame. A batch is treated as a path: each pose
        is warm-started from its neighbour, so the solution is continuous.
    q0 : array_like, shape (n,), optional
        Initial guess (for a batch: the configuration before the first pose).
        Default: the middle of the joint limits.
    tol : float
        Convergence threshold on ``‖e‖`` (m and rad mixed, as in the twist).

    Returns
    -------
    q : ndarray, shape (n,) or (N, n)

    Raises
    ------
    UnreachableError
        If a pose cannot be reached (the iteration stalls with a residual).
    """
    Tb, single = batch_poses(T)
    N = Tb.shape[0]
    q0 = _default_q0(robot) if q0 is None else batch_vectors(q0, robot.n, "q0")[0][0]
    if N == 1:
        q, ok, err = _iterate(robot, Tb, q0[None], tol=tol, max_iter=max_iter)
    else:
        q, ok, err = _solve_path(robot, Tb, q0, tol=tol, max_iter=max_iter)
    if not np.all(ok):  # before calling a pose unreachable, restart it from other guesses
        i = int(np.argmax(~ok))
        for guess in _restarts(robot, q0):
            qi, oki, _ = _iterate(robot, Tb[i:i + 1], guess[None], tol=tol, max_iter=max_iter)
            if oki[0]:
                q[i], ok[i] = qi[0], True
                break
        if N > 1 and ok[i] and not np.all(ok):
            rest, ok_rest, _ = _solve_path(robot, Tb[i + 1:], q[i], tol=tol, max_iter=max_iter)
            q[i + 1:], ok[i + 1:] = rest, ok_rest
    if not np.all(ok):
        i = int(np.argmax(~ok))
        e = pose_error(Tb[i:i + 1], robot.fkine(q[i])[None])[0]
        where = "the pose" if single else f"pose {i} of {N}"
        raise UnreachableError(
            f"{where} is out of reach of {robot.name}: best position error "
            f"{np.linalg.norm(e[:3]) * 1000:.3f} mm, orientation error "
            f"{np.degrees(np.linalg.norm(e[3:])):.3f} deg after {max_iter} iterations",
            index=None if single else i)
    rev = robot.sigma == 0
    path = np.vstack([q0[None], q])  # unwrap along the path, starting next to q0
    path[:, rev] = np.unwrap(path[:, rev], axis=0)
    q = path[1:]
    return q[0] if single else q


def _restarts(robot, q0, k: int = N_RESTARTS) -> np.ndarray:
    """Other initial guesses for a pose that failed from ``q0``: zeros, the middle of the
    limits and ``k`` seeded random configurations inside them (deterministic)."""
    lo, hi = robot.qlim
    lo = np.where(np.isfinite(lo), lo, -np.pi)
    hi = np.where(np.isfinite(hi), hi, np.pi)
    rng = np.random.default_rng(20240611)
    guesses = np.vstack([np.zeros(robot.n), 0.5 * (lo + hi), rng.uniform(lo, hi, (k, robot.n))])
    if robot.kind != "dh":  # limits in other coordinates (IRB-6: ABB); use them as angles
        guesses = guesses[:1]
    return guesses[np.any(np.abs(guesses - q0) > 1e-12, axis=1)]


def _solve_path(robot, Tb, q0, *, tol, max_iter):
    N = Tb.shape[0]
    anchors = np.unique(np.linspace(0, N - 1, min(N, N_ANCHORS)).round().astype(int))
    qa = np.empty((anchors.size, robot.n))
    prev = q0
    for j, i in enumerate(anchors):
        qi, ok, _ = _iterate(robot, Tb[i:i + 1], prev[None], tol=tol, max_iter=max_iter)
        qa[j] = prev = _wrap_near(robot, qi[0], prev)
    idx = np.arange(N)
    guess = np.column_stack([np.interp(idx, anchors, qa[:, k]) for k in range(robot.n)])
    q, ok, err = _iterate(robot, Tb, guess, tol=tol, max_iter=max_iter)
    for i in np.flatnonzero(~ok):  # rare: retry from the neighbour, in path order
        start = q[i - 1] if i > 0 and ok[i - 1] else q0
        qi, oki, erri = _iterate(robot, Tb[i:i + 1], start[None], tol=tol, max_iter=max_iter)
        q[i], ok[i], err[i] = qi[0], oki[0], erri[0]
        if not oki[0]:
            break  # the caller reports this first unreachable pose; no need to try the rest
    return q, ok, err
