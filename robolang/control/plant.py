"""The simulated robot: rigid-body dynamics on Pinocchio with drives, friction and gravity.

The plant is a *different* robot from the controller's model on purpose (docs/control.md): the
servo's torque feedforward comes from the model, the plant is what the motors actually
move. :func:`plant_robot` builds it from the model:

* ``"exact"`` — the model itself;
* ``"masses"`` (the Controller's default) — every link's mass and inertia ×1.10
  (centres of mass unchanged);
* ``"payload"`` — a point mass (:data:`DEFAULT_PAYLOAD`, kg) at the tool centre point
  that the model does not know about;
* ``"payload+masses"`` — both.

Forward dynamics (docs/control.md, "The plant") ``q̈ = M_a(q)⁻¹·(τ − C(q,q̇)·q̇ − g(q) − F(q̇))`` with the armature
``M_a = M + diag(G²·Jm)`` by Pinocchio's ABA; friction
``F(q̇) = G²·B·q̇ + |G|·Tc±·tanh(q̇/ε)`` — the Coulomb step regularised over
``ε = 0.01 rad/s`` (:data:`COULOMB_EPS`) so that an explicit integrator does not chatter
at rest. The motor torque is held over the servo period (zero-order hold), and so is the
friction torque evaluated at the start of the period (its ε keeps the explicit step stable:
``dt·|G|·Tc/(ε·M_jj) < 2``); the rigid-body state is integrated with ``substeps``
semi-implicit (symplectic) Euler steps
``q̇ ← q̇ + h·q̈(q, q̇, τ)``, ``q ← q + h·q̇``, ``h = dt/substeps``: deterministic, no adaptive
step, the same numbers on every run.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..errors import InputError
from ..robot.constants import GRAVITY
from ..robot.dynamics import build_model

#: Payload of the ``"payload"`` plant, kg, at the tool centre point.
DEFAULT_PAYLOAD = 3.0
#: Scale on link masses and inertias of the ``"masses"`` plant.
MASS_SCALE = 1.10
#: Regularisation speed of the Coulomb friction, rad/s (m/s for prismatic joints).
COULOMB_EPS = 0.01

from ..plants import PLANTS  # noqa: E402  (re-exported: robolang.control.PLANTS)


def plant_robot(model, plant="masses", *, payload: float = DEFAULT_PAYLOAD):
    """The robot the simulation moves, derived from the controller's ``model``.

    Parameters
    ----------
    model : robolang.robot.Robot
        The controller's model (its fingerprint keys the cache; it is not changed).
    plant : str or Robot
        One of :data:`PLANTS`, or a ready :class:`~robolang.robot.Robot` with ``model.n``
        joints.
    payload : float
        Point mass at the tool centre point for the payload plants, kg.

    Returns
    -------
    Robot
    """
    if not isinstance(plant, str):
        if getattr(plant, "n", None) != model.n or not hasattr(plant, "dyn"):
            raise InputError(f"plant must be one of {', '.join(PLANTS)} or a robot with "
                             f"{model.n} joints")
        return plant
    if plant not in PLANTS:
        raise InputError(f"unknown plant {plant!r}; choose one of {', '.join(PLANTS)}")
    if plant == "exact":
        return model
    if not hasattr(model, "dyn"):   # a URDF robot: its Pinocchio model, scaled
        if "payload" in plant and not (np.isfinite(float(payload)) and float(payload) >= 0):
            raise InputError(f"payload must be a mass >= 0 kg, got {payload}")
        return model.plant_copy(MASS_SCALE if "masses" in plant else 1.0,
                                float(payload) if "payload" in plant else 0.0)
    dyn = model.dyn.copy()  # (n, 20): α a θ d σ m rx ry rz Ixx Iyy Izz Ixy Iyz Ixz Jm G B Tc+ Tc-
    if "masses" in plant:
        dyn[:, 5] *= MASS_SCALE
        dyn[:, 9:15] *= MASS_SCALE
    if "payload" in plant:
        payload = float(payload)
        if not np.isfinite(payload) or payload < 0:
            raise InputError(f"payload must be a mass >= 0 kg, got {payload}")
        dyn[-1, 5:15] = _add_point_mass(dyn[-1, 5:15], payload, _tcp_in_last_frame(model))
    return _rebuild(model, dyn)


def _tcp_in_last_frame(model) -> np.ndarray:
    """The tool centre point in the last DH link frame, (3,) — ``tool`` is given there."""
    return np.asarray(model.tool, dtype=float)[:3, 3].copy()


def _add_point_mass(row: np.ndarray, mp: float, p: np.ndarray) -> np.ndarray:
    """Add a point mass ``mp`` at ``p`` (link frame) to ``m rx ry rz Ixx Iyy Izz Ixy Iyz Ixz``.

    New centre ``c' = (m·c + mp·p)/(m + mp)``; inertia about it by the parallel-axis
    theorem ``I' = I + m·(|d|²·1 − d·dᵀ) + mp·(|e|²·1 − e·eᵀ)`` with ``d = c − c'``,
    ``e = p − c'``.
    """
    out = row.copy()
    m, c = row[0], row[1:4]
    Ixx, Iyy, Izz, Ixy, Iyz, Ixz = row[4:10]
    I = np.array([[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]])
    M = m + mp
    if M <= 0:
        return out
    cn = (m * c + mp * p) / M
    d, e = c - cn, p - cn
    I = I + m * (d @ d * np.eye(3) - np.outer(d, d)) + mp * (e @ e * np.eye(3) - np.outer(e, e))
    out[0], out[1:4] = M, cn
    out[4:10] = [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[1, 2], I[0, 2]]
    return out


def _rebuild(model, dyn: np.ndarray):
    from ..robot import from_arrays
    meta, arrays = model.to_arrays()
    arrays = dict(arrays)
    arrays["dyn"] = dyn
    robot = from_arrays(meta, arrays)
    robot.name = f"{model.name} plant"
    return robot


class Plant:
    """Forward dynamics and the fixed-step integrator of the simulated robot.

    Parameters
    ----------
    robot : Robot
        The plant robot (:func:`plant_robot`).
    dt : float
        Servo period (the torque is held over it), s.
    substeps : int
        Semi-implicit Euler steps per servo period.
    gravity : (3,) array_like
    """

    def __init__(self, robot, *, dt: float = 0.001, substeps: int = 2, gravity=GRAVITY):
        substeps = int(substeps)
        if substeps < 1:
            raise InputError(f"substeps must be >= 1, got {substeps}")
        self.robot = robot
        self.dt = float(dt)
        self.substeps = substeps
        self.h = self.dt / substeps
        self.model = build_model(robot, armature=True, gravity=gravity)
        self.data = self.model.createData()
        G = np.asarray(robot.G, dtype=float)
        self.viscous = G ** 2 * np.asarray(robot.B, dtype=float)
        a = np.abs(G) * robot.Tc[:, 0]           # Coulomb level for q̇ > 0
        b = -np.abs(G) * robot.Tc[:, 1]          # … for q̇ < 0 (Tc− is negative)
        self.coulomb_mean = 0.5 * (a + b)
        self.coulomb_skew = 0.5 * (a - b)
        self.symmetric = bool(np.all(self.coulomb_skew == 0))
        self.inv_eps = 1.0 / COULOMB_EPS

    def friction(self, qd) -> np.ndarray:
        """``G²·B·q̇ + |G|·Tc±·tanh(q̇/ε)``, shape of ``qd``.

        With ``a = |G|·Tc+`` and ``b = −|G|·Tc−``:
        ``((a + b)/2)·th + ((a − b)/2)·|th|``, ``th = tanh(q̇/ε)``.
        """
        th = np.tanh(np.asarray(qd) * self.inv_eps)
        f = self.viscous * qd + self.coulomb_mean * th
        if not self.symmetric:
            f = f + self.coulomb_skew * np.abs(th)
        return f

    def accel(self, q, qd, tau) -> np.ndarray:
        """``q̈`` (n,) for one state and applied motor torque (joint side)."""
        return pin.aba(self.model, self.data, q, qd, tau - self.friction(qd)).copy()

    def step(self, x: np.ndarray, tau: np.ndarray) -> None:
        """Advance the state ``x = [q; q̇]`` (2n,) in place by one servo period at torque ``tau``."""
        n = x.size // 2
        q, qd = x[:n], x[n:]
        f = tau - self.friction(qd)
        for _ in range(self.substeps):
            a = pin.aba(self.model, self.data, q, qd, f)
            qd += a * self.h
            q += qd * self.h
