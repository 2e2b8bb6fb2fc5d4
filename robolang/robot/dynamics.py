"""Rigid-body dynamics of a DH robot on Pinocchio.

Pinocchio does the work (RNEA, CRBA, ABA, and their batched ``…InParallel``
variants over a :class:`pinocchio.ModelPool`); this module only builds the
Pinocchio model from the DH description and adds the drive terms that the
Robotics Toolbox convention puts on top (docs/architecture.md, docs/control.md "The plant"):

* armature (motor inertia referred to the joint): ``G²·Jm·q̈``
* viscous friction ``G²·B·q̇`` and Coulomb friction ``|G|·Tc±·sgn(q̇)``
"""

from __future__ import annotations

import os

import numpy as np
import pinocchio as pin

from .constants import GRAVITY
from .dh import rotx, rotz, transl

# Batches at least this long are split over two threads.
_PARALLEL_MIN = 2000


def link_fixed_transforms(dh: np.ndarray, convention: str) -> tuple[np.ndarray, np.ndarray]:
    """Split the DH chain into fixed joint placements and body-frame offsets.

    Returns
    -------
    placements : ndarray, shape (n, 4, 4)
        Placement of joint i's (unmoved) frame in joint i−1's moving frame
        (joint 1: in the base frame). The joint then moves about/along its z axis.
    body : ndarray, shape (n, 4, 4)
        Link i's DH frame expressed in joint i's moving frame; the link's
        inertial data (given in the DH link frame) is mapped through it.

    Notes
    -----
    Standard DH: ``A_i = J_i(q)·F_i`` with ``F_i = Rz(θ_i)·Tz(d_i)·Tx(a_i)·Rx(α_i)``
    (θ, d the constant columns; rotation/translation about z commute with the
    joint motion), so joint i+1 sits at ``F_i`` and link i's frame is ``F_i``.
    Modified DH: ``A_i = Rx(α_{i-1})·Tx(a_{i-1})·Rz(θ_i)·Tz(d_i)·J_i(q)``, the
    link frame is the joint frame itself.
    """
    alpha, a, theta, d = dh[:, 0], dh[:, 1], dh[:, 2], dh[:, 3]
    n = dh.shape[0]
    placements = np.zeros((n, 4, 4))
    body = np.zeros((n, 4, 4))
    if convention == "standard":
        F = rotz(theta) @ transl(z=d) @ transl(x=a) @ rotx(alpha)
        placements[0] = np.eye(4)
        placements[1:] = F[:-1]
        body[:] = F
    else:
        placements[:] = rotx(alpha) @ transl(x=a) @ rotz(theta) @ transl(z=d)
        body[:] = np.eye(4)
    return placements, body


def build_model(robot, *, armature: bool, gravity=GRAVITY) -> pin.Model:
    """Build the Pinocchio model of ``robot`` (one RZ/PZ joint per DH row).

    Parameters
    ----------
    robot : Robot
    armature : bool
        Put ``G²·Jm`` on the model's armature (used by ABA for forward dynamics).
    gravity : (3,) array_like
        Gravity in the world frame; it is rotated into the robot's base frame.
    """
    placements, body = link_fixed_transforms(robot.dh, robot.convention)
    model = pin.Model()
    model.name = robot.name
    parent = 0
    for i in range(robot.n):
        jmodel = pin.JointModelPZ() if robot.sigma[i] else pin.JointModelRZ()
        M = placements[i]
        jid = model.addJoint(parent, jmodel, pin.SE3(M[:3, :3].copy(), M[:3, 3].copy()),
                             robot.names[i])
        m = robot.mass[i]
        c = robot.com[i]
        Ic = robot.link_inertia[i]
        inertia = pin.Inertia(float(m), c.copy(), Ic.copy())
        B = body[i]
        inertia = pin.SE3(B[:3, :3].copy(), B[:3, 3].copy()).act(inertia)
        model.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
        parent = jid
    if armature:
        model.armature = robot.G ** 2 * robot.Jm
    g_base = robot.base[:3, :3].T @ np.asarray(gravity, dtype=float)
    model.gravity = pin.Motion(g_base, np.zeros(3))
    return model


class Dynamics:
    """Pinocchio models and batch pools of one robot, built lazily, one per setting.

    A robot owns one of these; nothing is shared between robots.
    """

    def __init__(self, robot):
        self._robot = robot
        self._cache: dict = {}

    def _get(self, armature: bool, gravity) -> tuple[pin.Model, pin.Data, pin.ModelPool]:
        key = (bool(armature), tuple(float(g) for g in gravity))
        if key not in self._cache:
            model = build_model(self._robot, armature=armature, gravity=gravity)
            threads = max(1, min(2, os.cpu_count() or 1))
            self._cache[key] = (model, model.createData(), pin.ModelPool(model, threads), threads)
        model, data, pool, threads = self._cache[key]
        return model, data, pool, threads

    def rnea(self, q, qd, qdd, *, gravity) -> np.ndarray:
        """Rigid-body inverse dynamics (no drive terms), ``(N, n)`` in and out."""
        model, data, pool, threads = self._get(False, gravity)
        N = q.shape[0]
        if N == 1:
            return pin.rnea(model, data, q[0], qd[0], qdd[0]).copy()[np.newaxis]
        tau = np.empty((model.nv, N), order="F")
        nt = threads if N >= _PARALLEL_MIN else 1
        pin.rneaInParallel(nt, pool, _f(q), _f(qd), _f(qdd), tau)
        return tau.T

    def crba(self, q, *, armature: bool) -> np.ndarray:
        """Joint-space inertia matrices ``(N, n, n)`` (symmetrised)."""
        model, data, _, _ = self._get(armature, GRAVITY)
        out = np.empty((q.shape[0], model.nv, model.nv))
        for k in range(q.shape[0]):  # Pinocchio has no batched CRBA binding
            out[k] = pin.crba(model, data, q[k])
        # CRBA fills the upper triangle: mirror it, all samples at once
        return np.triu(out) + np.swapaxes(np.triu(out, 1), 1, 2)

    def aba(self, q, qd, tau, *, armature: bool, gravity) -> np.ndarray:
        """Forward dynamics ``q̈ = M⁻¹(τ − C(q,q̇)q̇ − g(q))`` by ABA, ``(N, n)``."""
        model, data, pool, threads = self._get(armature, gravity)
        N = q.shape[0]
        if N == 1:
            return pin.aba(model, data, q[0], qd[0], tau[0]).copy()[np.newaxis]
        out = np.empty((model.nv, N), order="F")
        nt = threads if N >= _PARALLEL_MIN else 1
        pin.abaInParallel(nt, pool, _f(q), _f(qd), _f(tau), out)
        return out.T


def _f(x: np.ndarray) -> np.ndarray:
    """``(N, n)`` C-order → ``(n, N)`` Fortran-order view, as Pinocchio's batch calls want."""
    return np.asfortranarray(x.T)
