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
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from .constants import GRAVITY
from .dh import rotx, rotz, transl
from .rnea_program import rnea_program

# Batches at least this long are split over two threads. A second thread pays for its
# wake-up only on long batches: with the other core busy, a 2,000-sample batch took 10 µs
# per sample on two threads against 0.6 µs on one (docs/performance.md, trajectory engine).
_PARALLEL_MIN = 8192
# Batches at least this long go through the model's generated RNEA program (its fixed
# cost, ≈ 0.1–0.3 ms of dispatch, is repaid from about a thousand samples on;
# docs/performance.md, "Trajectory engine").
_PROGRAM_MIN = 1024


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
    if hasattr(robot, "pinocchio_model"):      # a URDF robot has its own model
        return robot.pinocchio_model(armature=armature, gravity=gravity)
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


class DriveTerms(NamedTuple):
    """The drive terms ``rne`` adds to the rigid-body torque, per joint ``(n,)`` arrays.

    ``armature`` is ``G²·Jm`` (added as ``armature·q̈``) or None; ``friction`` is
    ``(viscous G²·B, |G|·Tc+, |G|·Tc−)`` or None: ``viscous·q̇`` plus ``|G|·Tc+`` where
    ``q̇ > standstill``, ``|G|·Tc−`` where ``q̇ < −standstill`` (docs/control.md).
    """

    armature: np.ndarray | None
    friction: tuple | None
    standstill: float


def add_drive_terms(tau, qd, qdd, drive):
    """``tau (N, n)`` plus the drive terms, in place where ``tau`` is writeable, with the
    same operations (and roundings) as ``tau += G²·Jm·q̈`` then ``tau += viscous·q̇ +
    coulomb``, the Coulomb term ``up·|G|Tc+ + down·|G|Tc−``; returns ``tau``."""
    if drive is None or (drive.armature is None and drive.friction is None):
        return tau
    if not tau.flags.writeable:
        tau = tau.copy()
    tmp = np.empty_like(tau)        # one reused temporary
    if drive.armature is not None:
        tau += np.multiply(drive.armature, qdd, out=tmp)
    if drive.friction is not None:
        visc, cp, cm = drive.friction
        up = np.greater(qd, drive.standstill)
        down = np.less(qd, -drive.standstill)
        coulomb = np.multiply(up, cp, out=tmp)
        coulomb += down * cm                               # |G|·Tc± (or 0 at standstill)
        tau += np.multiply(visc, qd) + coulomb
    return tau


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

    def rnea(self, q, qd, qdd, *, gravity, drive: DriveTerms | None = None) -> np.ndarray:
        """Inverse dynamics ``(N, n)`` in and out: rigid body, plus ``drive``'s terms.

        From :data:`_PROGRAM_MIN` samples on, the model's folded straight-line RNEA over
        all samples (:mod:`robolang.robot.rnea_program`, ≈ 2.5–3× faster than Pinocchio's
        one thread here), when the model has one, the drive terms added row by row; else
        Pinocchio's batched RNEA and :func:`add_drive_terms`. The two give the drive terms
        bit for bit alike.
        """
        model, data, pool, threads = self._get(False, gravity)
        N = q.shape[0]
        if N >= _PROGRAM_MIN:
            program = self._program(model, gravity)
            if program is not None:
                return program(q, qd, qdd, drive)
        if N == 1:
            tau = pin.rnea(model, data, q[0], qd[0], qdd[0]).copy()[np.newaxis]
        else:
            tau = np.empty((model.nv, N), order="F")
            nt = threads if N >= _PARALLEL_MIN else 1
            pin.rneaInParallel(nt, pool, _f(q), _f(qd), _f(qdd), tau)
            tau = tau.T
        return add_drive_terms(tau, qd, qdd, drive)

    def _program(self, model, gravity):
        """The folded RNEA of the model without armature for this gravity (traced once per
        model content in the process, :func:`robolang.robot.rnea_program.rnea_program`).
        Whether a batch runs it depends on its length alone, so a motion's torques are
        the same bits in every process."""
        key = ("program", tuple(float(g) for g in gravity))
        if key not in self._cache:
            self._cache[key] = rnea_program(model)
        return self._cache[key]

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


    def torque_bound(self, qd_abs, qdd_abs, *, gravity) -> np.ndarray:
        """Upper bound ``(n,)`` on ``|rnea(q, qd, qdd)|`` (no drive terms) over every
        configuration q and every ``|qd| ≤ qd_abs``, ``|qdd| ≤ qdd_abs`` (elementwise).

        Rotations keep lengths, so the Newton–Euler equations bound term by term (triangle
        inequality) without knowing q (docs/motion.md, "Shortest feasible time"). Forward,
        with ``W, A, V`` bounds on a joint frame's angular velocity, angular acceleration
        and origin acceleration: ``W_i = W_p + |q̇_i|``, ``A_i = A_p + |q̈_i| + W_p·|q̇_i|``,
        ``V_i = V_p + (A_p + W_p²)·|p_i|`` (``p_i`` the joint's offset in its parent frame;
        only its part off the parent's axis when the parent is on the base, whose motion
        is a pure turn about that fixed axis). A link of mass m, centre offset c and
        largest principal inertia λ has a net force ``|F| ≤ m·(V_i + (A_i + W_i²)·|c|)`` and
        moment ``|N| ≤ λ·(A_i + W_i²)``. The torque of joint j is the axis component of
        the moment of its subtree's forces about its origin, ``τ_j = a_j·Σ_i (N_i +
        d_ij × F_i)``, so ``|τ_j| ≤ Σ_i (|N_i| + ρ_ij·|F_i|)`` with ρ_ij a bound on the
        distance of link i's centre from the axis: the first offset's part off the axis
        plus the norms of the later offsets and of c. Gravity enters linearly (``rnea =
        rnea|_{g=0} + g(q)``) and is bounded apart the same way, ``|g_j| ≤ |g|·s_j·Σ_i
        m_i·ρ_ij``, with ``s_j = |ĝ × a_j|`` for a joint on the base (its axis fixed in the
        world: 0 for a vertical axis) and 1 otherwise. Conservative, never tight; all
        ``inf`` when a joint is not revolute (a slide changes the levers).

        Parameters
        ----------
        qd_abs, qdd_abs : (n,) arrays
            Largest joint speed and acceleration magnitudes.
        gravity : (3,) tuple
            Gravity in the world frame.

        Returns
        -------
        (n,) array
        """
        geo = self._bound_geometry(gravity)
        nj, par, iv = geo["nj"], geo["parents"], geo["iv"]
        qd_abs = np.abs(np.asarray(qd_abs, dtype=float))
        qdd_abs = np.abs(np.asarray(qdd_abs, dtype=float))
        qd = [0.0] + [float(qd_abs[iv[i]]) for i in range(1, nj)]
        qdd = [0.0] + [float(qdd_abs[iv[i]]) for i in range(1, nj)]
        lever, off, c = geo["lever"], geo["off"], geo["c"]
        W, A, V = [0.0] * nj, [0.0] * nj, [0.0] * nj
        F, Nn = np.zeros(nj), np.zeros(nj)
        for i in range(1, nj):
            p = par[i]
            V[i] = V[p] + (A[p] + W[p] * W[p]) * lever[i]
            W[i] = W[p] + qd[i]
            A[i] = A[p] + qdd[i] + W[p] * qd[i]
            F[i] = geo["mass"][i] * (V[i] + (A[i] + W[i] * W[i]) * c[i])
            Nn[i] = geo["lam"][i] * (A[i] + W[i] * W[i])
        dyn = geo["sub"] @ Nn + geo["rho"] @ F           # (nv,)
        for j in geo["base_joints"]:                     # joints on the base: tighter
            w1, a1 = qd[j], qdd[j]
            Wr, Ar, Ur, Vr = [0.0] * nj, [0.0] * nj, [0.0] * nj, [0.0] * nj
            total = 0.0
            for i in range(j, nj):
                if not geo["sub"][iv[j], i]:
                    continue
                if i > j:
                    p = par[i]
                    Ur[i] = Ur[p] + Wr[p] * off[i]
                    Vr[i] = Vr[p] + (Ar[p] + Wr[p] * Wr[p]) * off[i]
                    Wr[i] = Wr[p] + qd[i]
                    Ar[i] = Ar[p] + qdd[i] + Wr[p] * qd[i]
                rho = geo["rho"][iv[j], i]
                vrel = Ur[i] + Wr[i] * c[i]
                arel = Vr[i] + (Ar[i] + Wr[i] * Wr[i]) * c[i]
                total += (geo["mass"][i] * rho * (a1 * rho + 2.0 * w1 * vrel + arel)
                          + geo["lam"][i] * (a1 + 3.0 * w1 * Wr[i] + Ar[i] + Wr[i] * Wr[i]))
            dyn[iv[j]] = min(dyn[iv[j]], total)
        out = dyn + geo["grav"]
        if not geo["revolute"].all():      # a slide changes the levers: no bound at all
            out[:] = np.inf
        return out

    def _bound_geometry(self, gravity) -> dict:
        """The configuration-free constants of :meth:`torque_bound`, computed once per model:
        offsets (``lever``: off the parent's axis for a child of a base joint), centre
        offsets ``c``, masses, largest principal inertias ``lam``, the subtree mask
        ``sub (nv, nj)``, the axis-distance bounds ``rho (nv, nj)`` (first offset off the
        axis, later offsets and c whole) and the gravity bound ``grav (nv,)``."""
        key = ("bound", tuple(float(g) for g in gravity))
        if key in self._cache:
            return self._cache[key]
        model = self._get(False, gravity)[0]
        nj, nv = model.njoints, model.nv
        par = list(model.parents)
        kinds = [model.joints[i].shortname() for i in range(nj)]
        iv = [model.joints[i].idx_v for i in range(nj)]
        trans = [np.asarray(model.jointPlacements[i].translation, dtype=float) for i in range(nj)]
        off = [float(np.linalg.norm(t)) for t in trans]
        axes = [_axis(k) for k in kinds]

        def off_axis(v, j):
            """|v| without its part along joint j's axis (|v| when the axis is unknown)."""
            a = axes[j] if j > 0 else None
            return float(np.linalg.norm(v - (v @ a) * a if a is not None else v))

        lever_c = [np.asarray(model.inertias[i].lever, dtype=float) for i in range(nj)]
        c = [float(np.linalg.norm(x)) for x in lever_c]
        mass = np.array([model.inertias[i].mass for i in range(nj)])
        lam = np.array([0.0] + [float(np.linalg.eigvalsh(model.inertias[i].inertia)[-1])
                                for i in range(1, nj)])
        lever = [off[i] if i == 0 or par[i] == 0 or par[par[i]] != 0
                 else off_axis(trans[i], par[i]) for i in range(nj)]
        sub = np.zeros((nv, nj))
        rho = np.zeros((nv, nj))
        for j in range(1, nj):
            for i in range(j, nj):
                path, k = [], i
                while k > j:
                    path.append(k)
                    k = par[k]
                if k != j:
                    continue
                sub[iv[j], i] = 1.0
                rho[iv[j], i] = off_axis(lever_c[j], j) if not path else (
                    off_axis(trans[path[-1]], j) + sum(off[k] for k in path[:-1]) + c[i])
        g = np.asarray(model.gravity.linear, dtype=float)
        gn = float(np.linalg.norm(g))
        s = np.ones(nv)
        base_joints = []
        for j in range(1, nj):
            if par[j] == 0 and axes[j] is not None:
                base_joints.append(j)
                if gn > 0:
                    a = model.jointPlacements[j].rotation @ axes[j]
                    s[iv[j]] = float(np.linalg.norm(np.cross(g / gn, a)))
        revolute = np.zeros(nv, dtype=bool)
        for j in range(1, nj):
            revolute[iv[j]] = _revolute(kinds[j])
        geo = {"nj": nj, "parents": par, "iv": iv, "off": off, "lever": lever, "c": c,
               "mass": mass, "lam": lam, "sub": sub, "rho": rho,
               "grav": gn * s * (rho @ mass), "base_joints": base_joints,
               "revolute": revolute}
        self._cache[key] = geo
        return geo


#: Axes of Pinocchio's axis-aligned revolute joints (``shortname``), in the joint frame.
_AXES = {f"JointModelR{u}{k}": np.eye(3)[j] for j, k in enumerate("XYZ") for u in ("", "UB")}


def _revolute(kind: str) -> bool:
    """Whether a Pinocchio joint (by ``shortname``) turns about one fixed axis."""
    return kind in _AXES or kind in ("JointModelRevoluteUnaligned",
                                     "JointModelRevoluteUnboundedUnaligned")


def _axis(kind: str):
    """The joint's axis in its own frame for an axis-aligned revolute joint, else None."""
    return _AXES.get(kind)


def _f(x: np.ndarray) -> np.ndarray:
    """``(N, n)`` C-order → ``(n, N)`` Fortran-order view, as Pinocchio's batch calls want."""
    return np.asfortranarray(x.T)
