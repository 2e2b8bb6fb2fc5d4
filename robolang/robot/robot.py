"""A serial robot arm described by a Denavit–Hartenberg table.

The description follows docs/architecture.md ("robolang.robot"): one row per link of the 20-column matrix
``α a θ d σ m rx ry rz Ixx Iyy Izz Ixy Iyz Ixz Jm G B Tc+ Tc-`` (Robotics
Toolbox "dyn" convention), plus limits, a base and a tool transform.

Kinematics is numpy, vectorised over samples; dynamics is Pinocchio
(:mod:`robolang.robot.dynamics`). Every method takes one sample ``(n,)`` or a
batch ``(N, n)`` (poses ``(4, 4)`` or ``(N, 4, 4)``) and returns the matching
shape. Units are SI and radians throughout.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass

import numpy as np

from ..errors import InputError, ModelError
from ._arrays import batch_poses, batch_vectors, unbatch
from .constants import GRAVITY
from .dh import chain, dh_modified, dh_standard
from .dynamics import DriveTerms, Dynamics
from .pose import XYZABC, pose_from_xyzabc, xyzabc_from_pose

#: Column names of the 20-column robot matrix (docs/architecture.md, "robolang.robot").
DYN_COLUMNS = ("alpha", "a", "theta", "d", "sigma", "m", "rx", "ry", "rz",
               "Ixx", "Iyy", "Izz", "Ixy", "Iyz", "Ixz", "Jm", "G", "B", "Tc+", "Tc-")

#: Joint speeds below this (rad/s or m/s) count as standstill for Coulomb friction.
STANDSTILL = 1e-9


#: Samples per chunk of :meth:`Robot.fkine` (its temporaries stay within the cache).
_FK_CHUNK = 16384


@dataclass(frozen=True)
class LimitCoordinates:
    """How a robot's joint limits are expressed: names and units of the coordinates."""

    names: tuple[str, ...]
    units: tuple[str, ...]  # "rad" or "m" for each coordinate


class Robot:
    """A serial arm from a standard or modified DH table.

    Parameters
    ----------
    dh : array_like, shape (n, 4)
        Columns ``α a θ d``. For a revolute joint θ is a constant offset added
        to the joint variable; for a prismatic joint d is. With
        ``convention="modified"`` row i holds ``α_{i-1} a_{i-1} θ_i d_i``.
    sigma : array_like of int, shape (n,), optional
        0 revolute, 1 prismatic (default all revolute).
    dynamics : array_like, shape (n, 15), optional
        Columns ``m rx ry rz Ixx Iyy Izz Ixy Iyz Ixz Jm G B Tc+ Tc-``; the centre of
        mass and inertia are in the DH link frame. Default: massless links.
    qlim : array_like, shape (2, n), optional
        Lower and upper joint limits in :meth:`limit_coords` coordinates.
    qd_max, qdd_max, tau_max : array_like, shape (n,), optional
        Joint speed, acceleration and torque limits (joint side). Default inf.
    tool, base : array_like, shape (4, 4), optional
    names : sequence of str, optional
    """

    kind = "dh"
    #: Whether :meth:`ikine` is closed form: a batch either solves at once or raises
    #: UnreachableError naming its first unreachable pose, so planners need no cheap
    #: probe of reachability before the full solve (docs/motion.md).
    ik_closed_form = False
    #: Whether :meth:`ikine` solves every pose of a batch on its own and then only makes the
    #: batch continuous: ``ikine(T, q0, continuous=False)`` gives the solutions before that
    #: step and the robot's ``ik_unwrap(q0, q)`` is the step (changing nothing unless a step
    #: between neighbouring solutions reaches π), so a long path can be solved in chunks with
    #: the same result (docs/motion.md, "Joints"; the IRB-6 with its TCP on the tool axis).
    ik_per_pose = False
    #: :attr:`qlim` is a box on the joint values themselves (numerical IK clamps to it).
    qlim_on_joints = True
    #: Names and SI units of a target's components (docs/robots.md, "Pose convention").
    target_form = XYZABC
    #: Target components bounded by a joint's limits: ``(component, limit coordinate)``
    #: pairs (none for x y z a b c; the IRB-6's t4 t5 are its wrist angles).
    target_joint_limits: tuple = ()
    #: Singularity margins of the check of Cartesian motions (docs/motion.md, "Checks"):
    #: Yoshikawa's manipulability, for robots without named margins.
    singular_margin = {"manipulability": 1e-3}

    def __init__(self, dh, *, name="robot", convention="standard", sigma=None, dynamics=None,
                 qlim=None, qd_max=None, qdd_max=None, tau_max=None, tool=None, base=None,
                 names=None):
        dh = np.array(dh, dtype=float)
        if dh.ndim != 2 or dh.shape[1] != 4 or dh.shape[0] < 1:
            raise ModelError(f"DH table must have shape (n, 4), got {dh.shape}")
        n = dh.shape[0]
        if convention not in ("standard", "modified"):
            raise ModelError(f"convention must be 'standard' or 'modified', not {convention!r}")
        self.name = str(name)
        self.convention = convention
        self.dh = dh
        self.n = n
        self.sigma = np.zeros(n, dtype=int) if sigma is None else np.array(sigma, dtype=int)
        if self.sigma.shape != (n,) or not np.all(np.isin(self.sigma, (0, 1))):
            raise ModelError("sigma must be n values of 0 (revolute) or 1 (prismatic)")
        dyn = np.zeros((n, 15)) if dynamics is None else np.array(dynamics, dtype=float)
        if dyn.shape != (n, 15):
            raise ModelError(f"dynamics must have shape ({n}, 15), got {dyn.shape}")
        if np.any(dyn[:, 0] < 0):
            raise ModelError("link masses must not be negative")
        self._dyn15 = dyn
        self.names = tuple(names) if names is not None else tuple(f"q{i + 1}" for i in range(n))
        if len(self.names) != n:
            raise ModelError(f"need {n} joint names, got {len(self.names)}")
        inf = np.full(n, np.inf)
        self.qlim = np.array([-inf, inf]) if qlim is None else np.array(qlim, dtype=float)
        if self.qlim.shape != (2, n) or np.any(self.qlim[0] > self.qlim[1]):
            raise ModelError(f"qlim must have shape (2, {n}) with lower <= upper")
        self.qd_max = _limit(qd_max, n, "qd_max")
        self.qdd_max = _limit(qdd_max, n, "qdd_max")
        self.tau_max = _limit(tau_max, n, "tau_max")
        self.tool = _transform(tool, "tool")
        self.base = _transform(base, "base")
        self._dynamics = Dynamics(self)

    # ------------------------------------------------------------------ description
    @property
    def mass(self) -> np.ndarray:
        """Link masses, shape (n,)."""
        return self._dyn15[:, 0]

    @property
    def com(self) -> np.ndarray:
        """Centres of mass in the DH link frames, shape (n, 3)."""
        return self._dyn15[:, 1:4]

    @property
    def link_inertia(self) -> np.ndarray:
        """Inertia tensors about the centres of mass, shape (n, 3, 3)."""
        Ixx, Iyy, Izz, Ixy, Iyz, Ixz = self._dyn15[:, 4:10].T
        return np.stack([np.stack([Ixx, Ixy, Ixz], -1),
                         np.stack([Ixy, Iyy, Iyz], -1),
                         np.stack([Ixz, Iyz, Izz], -1)], -2)

    @property
    def Jm(self) -> np.ndarray:
        return self._dyn15[:, 10]

    @property
    def G(self) -> np.ndarray:
        return self._dyn15[:, 11]

    @property
    def B(self) -> np.ndarray:
        return self._dyn15[:, 12]

    @property
    def Tc(self) -> np.ndarray:
        """Coulomb friction ``(n, 2)``: columns Tc+ and Tc− (motor side)."""
        return self._dyn15[:, 13:15]

    @property
    def dyn(self) -> np.ndarray:
        """The 20-column robot matrix (:data:`DYN_COLUMNS`), shape (n, 20)."""
        return np.column_stack([self.dh, self.sigma.astype(float), self._dyn15])

    @property
    def limit_coordinates(self) -> LimitCoordinates:
        """Names and units of the coordinates in which :attr:`qlim` is given."""
        return LimitCoordinates(self.names, tuple("m" if s else "rad" for s in self.sigma))

    def limit_coords(self, q) -> np.ndarray:
        """Map joint values to the coordinates in which :attr:`qlim` is a box.

        The identity here; the IRB-6 overrides it with its ABB angles.
        """
        return np.asarray(q, dtype=float)

    def limit_rates(self, qd) -> np.ndarray:
        """Map joint rates (or accelerations) to rates of :meth:`limit_coords`.

        :attr:`qd_max` and :attr:`qdd_max` apply to these. The identity here; the
        IRB-6 gives ABB angle rates (its motors drive the ABB angles).
        """
        return np.asarray(qd, dtype=float)

    def dh_bounds(self) -> np.ndarray:
        """Bounds ``(2, n)`` on each DH joint value implied by :attr:`qlim` (for URDF)."""
        return self.qlim.copy()

    # ------------------------------------------------------------------ the language's forms
    # (docs/robots.md, "In the language"): shared by the DH and URDF robots; the IRB-6
    # overrides them with its x y z t4 t5 targets and ABB angles.
    @property
    def label(self) -> str:
        """The robot's name in messages (``"UR5"``, ``"PANDA"``)."""
        return str(getattr(self, "model_key", None) or self.name).upper()

    def home(self) -> np.ndarray:
        """The home pose ``(n,)`` (rad / m): every joint value 0, clipped into :attr:`qlim`
        (the Stanford arm's reach, whose range excludes 0, starts at its nearer limit;
        docs/robots.md, "Nothing above the robot layer"). The IRB-6 and the URDF robots
        have their own."""
        return np.clip(np.zeros(self.n), self.qlim[0], self.qlim[1])

    def from_limit_coords(self, L) -> np.ndarray:
        """Inverse of :meth:`limit_coords`: joint values of limit coordinates ``(..., n)``.

        The limit coordinates are also the language's joint angles (JANG, JHERE).
        """
        return np.array(L, dtype=float)

    def target_pose(self, v) -> np.ndarray:
        """Pose ``(4, 4)`` of a target of :attr:`target_form` (base frame, SI, rad)."""
        return pose_from_xyzabc(v)

    def target_of(self, q) -> np.ndarray:
        """The target ``(k,)`` of :attr:`target_form` of joint values ``q (n,)``."""
        return xyzabc_from_pose(self.fkine(q))

    @property
    def servo_bandwidth_hz(self) -> np.ndarray:
        """Default closed-loop bandwidths of the joint servos ``(n,)``, Hz: 15 on the
        first three (the arm's heavy joints), 20 on the others (docs/control.md)."""
        return np.where(np.arange(self.n) < 3, 15.0, 20.0)

    def with_tool(self, d) -> "Robot":
        """This robot (taken as the bare flange) with its tool centre point at ``d``
        ``(3,)`` m in the flange frame (TOOL dx dy dz); a new robot."""
        from .dh import transl
        from . import from_arrays
        d = np.asarray(d, dtype=float).reshape(3)
        if not np.all(np.isfinite(d)) or np.any(np.abs(d) > 1.0):
            raise InputError(f"TOOL: each offset must be within 1000 mm, got "
                             f"{' '.join(f'{v * 1000.0:g}' for v in d)}")
        meta, arrays = self.to_arrays()
        arrays = dict(arrays)
        arrays["tool"] = np.asarray(self.tool, dtype=float) @ transl(*d)
        return from_arrays(meta, arrays)

    @classmethod
    def from_dyn(cls, dyn, **kwargs) -> "Robot":
        """Build a robot from the 20-column matrix ``(n, 20)`` (:data:`DYN_COLUMNS`)."""
        dyn = np.asarray(dyn, dtype=float)
        if dyn.ndim != 2 or dyn.shape[1] != 20:
            raise ModelError(f"robot matrix must have shape (n, 20), got {dyn.shape}")
        return cls(dyn[:, :4], sigma=dyn[:, 4].round().astype(int), dynamics=dyn[:, 5:], **kwargs)

    def to_arrays(self) -> tuple[dict, dict[str, np.ndarray]]:
        """The robot as JSON-able metadata and float64 arrays (wire and cache form).

        ``robolang.robot.from_arrays(*robot.to_arrays())`` rebuilds an equal robot.
        """
        meta = {"kind": self.kind, "name": self.name, "convention": self.convention,
                "names": list(self.names)}
        arrays = {"dyn": self.dyn, "qlim": self.qlim, "qd_max": self.qd_max,
                  "qdd_max": self.qdd_max, "tau_max": self.tau_max,
                  "tool": self.tool, "base": self.base}
        return meta, {k: np.ascontiguousarray(v, dtype="<f8") for k, v in arrays.items()}

    def fingerprint(self) -> str:
        """SHA-256 of the full description: equal robots have equal fingerprints."""
        meta, arrays = self.to_arrays()
        h = hashlib.sha256(json.dumps(meta, sort_keys=True).encode())
        for k in sorted(arrays):
            h.update(k.encode())
            h.update(np.asarray(arrays[k].shape, dtype="<i8").tobytes())
            h.update(arrays[k].tobytes())
        return h.hexdigest()

    def __repr__(self) -> str:
        joints = "".join("P" if s else "R" for s in self.sigma)
        return f"{type(self).__name__}({self.name!r}, {self.n} joints {joints}, {self.convention} DH)"

    # ------------------------------------------------------------------ kinematics
    def link_transforms(self, q) -> np.ndarray:
        """Link transforms ``A_i(q_i)``, shape ``(N, n, 4, 4)`` for a batch ``(N, n)``."""
        q = np.asarray(q, dtype=float)
        alpha, a, theta, d = self.dh.T
        rev = self.sigma == 0
        th = np.where(rev, q + theta, theta)
        dd = np.where(rev, d, q + d)
        if self.convention == "standard":
            return dh_standard(th, dd, a, alpha)
        return dh_modified(th, dd, a, alpha)

    def fkine_all(self, q) -> np.ndarray:
        """All link frames in the world: ``(n+2, 4, 4)`` per sample.

        Frame 0 is the base, frames 1…n the DH link frames, the last the tool.
        Returns ``(n+2, 4, 4)`` or ``(N, n+2, 4, 4)``.
        """
        qb, single = batch_vectors(q, self.n)
        A = self.link_transforms(qb)
        N = qb.shape[0]
        frames = np.empty((N, self.n + 2, 4, 4))
        frames[:, 0] = self.base
        for i in range(self.n):
            frames[:, i + 1] = frames[:, i] @ A[:, i]
        frames[:, -1] = frames[:, -2] @ self.tool
        return unbatch(frames, single)

    def fkine(self, q) -> np.ndarray:
        """Tool pose in the world frame ``base·A_1·…·A_n·tool``: ``(4, 4)`` or ``(N, 4, 4)``."""
        qb, single = batch_vectors(q, self.n)
        alpha, a, theta, d = self.dh.T
        rev = self.sigma == 0
        N = qb.shape[0]
        T = np.empty((N, 4, 4))
        # in chunks whose temporaries stay in the cache (the cost per sample of a long
        # batch stays that of a short one; every sample's arithmetic is the same)
        for lo in range(0, N, _FK_CHUNK):
            qc = qb[lo:lo + _FK_CHUNK]
            th = np.where(rev, qc + theta, theta)
            dd = np.where(rev, d, qc + d)
            np.matmul(chain(self.base, th, dd, a, alpha, self.convention), self.tool,
                      out=T[lo:lo + _FK_CHUNK])
        return unbatch(T, single)

    def jacob0(self, q) -> np.ndarray:
        """Geometric Jacobian in the world frame, rows ``[vx vy vz ωx ωy ωz]``.

        For joint i with axis ``z`` through ``o`` and tool point ``p``:
        revolute ``[z × (p − o); z]``, prismatic ``[z; 0]`` (Lynch & Park §5.1).
        Returns ``(6, n)`` or ``(N, 6, n)``.
        """
        qb, single = batch_vectors(q, self.n)
        frames = self.fkine_all(qb)
        # joint i moves about z of frame i-1 (standard) or frame i (modified)
        jf = frames[:, :-2] if self.convention == "standard" else frames[:, 1:-1]
        z = jf[..., :3, 2]
        o = jf[..., :3, 3]
        p = frames[:, -1, :3, 3][:, None, :]
        rev = (self.sigma == 0)[None, :, None]
        Jv = np.where(rev, np.cross(z, p - o), z)
        Jw = np.where(rev, z, 0.0)
        J = np.concatenate([Jv, Jw], axis=2).transpose(0, 2, 1)
        return unbatch(J, single)

    def manipulability(self, q) -> np.ndarray:
        """Yoshikawa's measure ``√det(J·Jᵀ)`` (``√det(Jᵀ·J)`` when n < 6).

        Returns a float or ``(N,)``.
        """
        qb, single = batch_vectors(q, self.n)
        J = self.jacob0(qb)
        JJ = J @ np.swapaxes(J, 1, 2) if self.n >= 6 else np.swapaxes(J, 1, 2) @ J
        m = np.sqrt(np.clip(np.linalg.det(JJ), 0.0, None))
        return m[0] if single else m

    def kinematic_chain(self):
        """The robot's :class:`~robolang.robot.chain.SerialChain` (numerical IK's kernel),
        rebuilt only when :attr:`tool` or :attr:`base` changed."""
        from .chain import dh_chain
        key = (self.tool.tobytes(), self.base.tobytes())
        cached = getattr(self, "_chain_cache", None)
        if cached is None or cached[0] != key:
            cached = self._chain_cache = (key, dh_chain(self))
        return cached[1]

    def ikine(self, T, q0=None, **kwargs) -> np.ndarray:
        """Numerical inverse kinematics along a path (damped Gauss–Newton, warm-started).

        See :func:`robolang.robot.ikine.ikine_path`. Returns ``(n,)`` or ``(N, n)``.
        """
        from .ikine import ikine_dls
        return ikine_dls(self, T, q0=q0, **kwargs)

    # ------------------------------------------------------------------ dynamics
    def friction(self, qd) -> np.ndarray:
        """Joint friction torque ``G²·B·q̇ + |G|·Tc±·sgn(q̇)`` (Toolbox convention).

        Tc+ applies for q̇ > :data:`STANDSTILL`, Tc− for q̇ < −STANDSTILL, nothing in
        between. This is the torque the motor must supply against friction (positive
        with q̇ > 0). The tiny standstill band keeps rounding noise (velocities of
        1e-14 rad/s from differenced positions of a joint that stands still) from
        switching the Coulomb term; the Toolbox's rule is the same with a band of 0.
        """
        qd = np.asarray(qd, dtype=float)
        G = self.G
        coulomb = np.where(qd > STANDSTILL, self.Tc[:, 0],
                           np.where(qd < -STANDSTILL, self.Tc[:, 1], 0.0))
        return G ** 2 * self.B * qd + np.abs(G) * coulomb

    def rne(self, q, qd, qdd, *, armature=False, friction=False, gravity=GRAVITY) -> np.ndarray:
        """Inverse dynamics ``τ = M(q)·q̈ + C(q,q̇)·q̇ + g(q) [+ G²Jm·q̈] [+ F(q̇)]``.

        Recursive Newton–Euler: on long batches the model's generated straight-line
        RNEA (:mod:`robolang.robot.rnea_program`), else Pinocchio's (batched with
        ``rneaInParallel``); both the same to rounding (docs/performance.md).
        With ``armature`` and ``friction`` it equals the Robotics Toolbox's ``rne``.

        Parameters
        ----------
        q, qd, qdd : array_like, shape (n,) or (N, n)
        gravity : (3,) array_like
            Gravity acceleration in the world frame, m/s².

        Returns
        -------
        tau : ndarray, shape (n,) or (N, n)
        """
        qb, single = batch_vectors(q, self.n, "q")
        qdb, _ = batch_vectors(qd, self.n, "qd")
        qddb, _ = batch_vectors(qdd, self.n, "qdd")
        if not (qb.shape == qdb.shape == qddb.shape):
            from ..errors import InputError
            raise InputError(f"q, qd, qdd must have the same shape, got {qb.shape}, "
                             f"{qdb.shape}, {qddb.shape}")
        G = self.G
        Gabs = np.abs(G)
        drive = DriveTerms(G ** 2 * self.Jm if armature else None,
                           (G ** 2 * self.B, Gabs * self.Tc[:, 0], Gabs * self.Tc[:, 1])
                           if friction else None, STANDSTILL)
        tau = self._dynamics.rnea(qb, qdb, qddb, gravity=_gravity(gravity), drive=drive)
        return unbatch(tau, single)

    def torque_bound(self, qd_abs, qdd_abs, *, gravity=GRAVITY) -> np.ndarray:
        """Upper bound ``(n,)`` on ``|rne(q, qd, qdd, armature=True, friction=True)|`` over
        every configuration and every ``|qd| ≤ qd_abs``, ``|qdd| ≤ qdd_abs``.

        The rigid-body part from :meth:`Dynamics.torque_bound` (Newton–Euler bounded term
        by term), plus ``|G²·Jm|·qdd_abs + G²·B·qd_abs + |G|·max|Tc±|``. Conservative: a
        motion whose peaks give a bound within :attr:`tau_max` cannot exceed it anywhere
        (the shortest-time search then skips sampling torques, docs/motion.md).

        Parameters
        ----------
        qd_abs, qdd_abs : (n,) array_like

        Returns
        -------
        (n,) array (``inf`` for joints it cannot bound)
        """
        qd_abs = np.abs(np.asarray(qd_abs, dtype=float).reshape(self.n))
        qdd_abs = np.abs(np.asarray(qdd_abs, dtype=float).reshape(self.n))
        rigid = self._dynamics.torque_bound(qd_abs, qdd_abs, gravity=_gravity(gravity))
        G = self.G
        drive = (np.abs(G ** 2 * self.Jm) * qdd_abs + np.abs(G ** 2 * self.B) * qd_abs
                 + np.abs(G) * np.abs(self.Tc).max(axis=1))
        return rigid + drive

    def gravload(self, q, *, gravity=GRAVITY) -> np.ndarray:
        """Gravity torques ``g(q)``, shape (n,) or (N, n)."""
        qb, single = batch_vectors(q, self.n)
        z = np.zeros_like(qb)
        return unbatch(self._dynamics.rnea(qb, z, z, gravity=_gravity(gravity)), single)

    def inertia(self, q, *, armature=False) -> np.ndarray:
        """Joint-space inertia matrix ``M(q)`` (CRBA), ``(n, n)`` or ``(N, n, n)``.

        With ``armature`` the reflected motor inertia ``G²·Jm`` is on the diagonal.
        """
        qb, single = batch_vectors(q, self.n)
        return unbatch(self._dynamics.crba(qb, armature=armature), single)

    def accel(self, q, qd, tau, *, armature=False, friction=False, gravity=GRAVITY) -> np.ndarray:
        """Forward dynamics ``q̈ = M⁻¹·(τ − C(q,q̇)·q̇ − g(q) − F(q̇))`` (ABA).

        The inverse of :meth:`rne` with the same flags. Shape (n,) or (N, n).
        """
        qb, single = batch_vectors(q, self.n, "q")
        qdb, _ = batch_vectors(qd, self.n, "qd")
        taub, _ = batch_vectors(tau, self.n, "tau")
        if friction:
            taub = taub - self.friction(qdb)
        qdd = self._dynamics.aba(qb, qdb, taub, armature=armature, gravity=_gravity(gravity))
        return unbatch(qdd, single)

    # ------------------------------------------------------------------ export
    def shapes(self):
        """The primitive parts the robot is drawn and collision-checked with
        (:func:`robolang.robot.shapes.dh_shapes`)."""
        from .shapes import dh_shapes
        return dh_shapes(self)

    def to_urdf(self) -> str:
        """The robot as a URDF document (see :mod:`robolang.robot.urdf`)."""
        from .urdf import robot_to_urdf
        return robot_to_urdf(self)


def _limit(x, n: int, name: str) -> np.ndarray:
    if x is None:
        return np.full(n, np.inf)
    a = np.array(x, dtype=float).reshape(-1)
    if a.shape != (n,) or np.any(a <= 0) or np.any(np.isnan(a)):
        raise ModelError(f"{name} must be {n} positive values")
    return a


def _transform(T, name: str) -> np.ndarray:
    if T is None:
        return np.eye(4)
    try:
        Tb, _ = batch_poses(T, name)
    except ValueError as exc:
        raise ModelError(str(exc)) from exc
    return Tb[0].copy()


def _gravity(g) -> tuple[float, float, float]:
    g = np.asarray(g, dtype=float)
    if g.shape != (3,) or not np.all(np.isfinite(g)):
        from ..errors import InputError
        raise InputError(f"gravity must be 3 finite values, got {g!r}")
    return tuple(float(v) for v in g)
