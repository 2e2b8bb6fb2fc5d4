"""An independent recursive Newton–Euler in plain numpy, from the textbook equations.

Standard DH only, one sample at a time (clarity over speed): outward
recursion of angular velocity/acceleration and linear acceleration, then
inward recursion of forces and moments (Luh, Walker & Paul 1980; the form of
Corke's ``rne_dh``). Used only by the tests as a reference for the
Pinocchio-based dynamics.
"""

import numpy as np

Z0 = np.array([0.0, 0.0, 1.0])


def _link_rotation(theta, alpha):
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array([[ct, -st * ca, st * sa], [st, ct * ca, -ct * sa], [0.0, sa, ca]])


def rne_reference(robot, q, qd, qdd, gravity=(0.0, 0.0, -9.81), armature=False, friction=False):
    """Joint torques ``(n,)`` for one sample of a standard-DH robot with identity base."""
    assert robot.convention == "standard"
    n = robot.n
    alpha, a, theta, d = robot.dh.T
    rev = robot.sigma == 0
    th = np.where(rev, q + theta, theta)
    dd = np.where(rev, d, q + d)
    Rm = [_link_rotation(th[i], alpha[i]) for i in range(n)]
    pstar = [np.array([a[i], dd[i] * np.sin(alpha[i]), dd[i] * np.cos(alpha[i])]) for i in range(n)]
    w = np.zeros(3)
    wd = np.zeros(3)
    vd = -np.asarray(gravity, dtype=float)  # the base accelerates upward instead of gravity
    F, N = [], []
    for i in range(n):
        Rt = Rm[i].T
        ps = pstar[i]
        if rev[i]:
            w_new = Rt @ (w + Z0 * qd[i])
            wd = Rt @ (wd + Z0 * qdd[i] + np.cross(w, Z0 * qd[i]))
            w = w_new
            vd = np.cross(wd, ps) + np.cross(w, np.cross(w, ps)) + Rt @ vd
        else:
            w = Rt @ w
            wd = Rt @ wd
            vd = (Rt @ (Z0 * qdd[i] + vd) + np.cross(wd, ps)
                  + 2.0 * np.cross(w, Rt @ Z0 * qd[i]) + np.cross(w, np.cross(w, ps)))
        r = robot.com[i]
        I = robot.link_inertia[i]
        vc = np.cross(wd, r) + np.cross(w, np.cross(w, r)) + vd
        F.append(robot.mass[i] * vc)
        N.append(I @ wd + np.cross(w, I @ w))
    tau = np.zeros(n)
    f = np.zeros(3)
    nn = np.zeros(3)
    for i in reversed(range(n)):
        ps = pstar[i]
        R = np.eye(3) if i == n - 1 else Rm[i + 1]
        nn = R @ (nn + np.cross(R.T @ ps, f)) + np.cross(ps + robot.com[i], F[i]) + N[i]
        f = R @ f + F[i]
        axis = Rm[i].T @ Z0
        tau[i] = nn @ axis if rev[i] else f @ axis
    if armature:
        tau += robot.G ** 2 * robot.Jm * qdd
    if friction:
        Tc = np.where(qd > 0, robot.Tc[:, 0], np.where(qd < 0, robot.Tc[:, 1], 0.0))
        tau += robot.G ** 2 * robot.B * qd + np.abs(robot.G) * Tc
    return tau


def inertia_reference(robot, q, armature=False):
    """``M(q)`` column by column: ``M e_j = τ(q, 0, e_j)`` without gravity."""
    n = robot.n
    zero = np.zeros(n)
    return np.column_stack([rne_reference(robot, q, zero, np.eye(n)[j], gravity=(0, 0, 0),
                                          armature=armature) for j in range(n)])
