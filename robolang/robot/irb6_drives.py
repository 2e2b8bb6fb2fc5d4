"""Joint ↔ motor maps of the ABB IRB-6 (gears on axes 1, 4, 5; ball screws on 2, 3).

The structure is the Lund thesis' (§5.3 "Motorvinklar"; docs/irb6.md, "Drives"):

* axes 1 and 4 through gears, ``q1 = n1·s1``, ``q4 = n4·s4``;
* axes 2 and 3 through ball screws: the screw of length ``x = n·s/360 + x0``
  (n the lead in mm per motor revolution, s in degrees) is the third side of a
  triangle whose other two sides are fixed, so the joint angle is an arccos of x;
* axis 5 coupled to motor 4, ``q5 = n5·(s5 − s4/n4)`` in the thesis' print.

All maps here are in **ABB angles** (:func:`robolang.robot.irb6.dh_to_abb`),
where each axis depends on its own motor only: the thesis itself notes that the
coupling between joints 2 and 3 vanishes in ABB's angle definition, and the
same parallelogram/chain makes the wrist bend ``q4_abb`` absolute, so motor 4
sets ``q4_abb`` (not the DH ``q4``). Units: SI and radians (screw lengths in m,
motor angles in rad; ``x = lead·s/(2π) + x0``).

Screw geometry (crank 140 mm, screw hinge at (154.59, 190) mm from the joint
axis, screw 133…333 mm) is one published layout; the gear ratios, screw leads,
screw zero points ``x0``, the angle offsets of the triangles and the wrist
coupling are **not published** and are assumptions chosen so that the motors
run at a few thousand rpm at the joint speed limits (docs/irb6.md, "Drives").

The joint angle of a screw axis is ``q_abb = φ − φ0`` with
``φ = arccos((D² + E² − x²)/(2·D·E))`` the triangle angle at the joint axis
(D crank, E distance joint axis–hinge): the thesis' ``q2 = 270° − a − b − φ``
(DH) is the same with ``φ0 = 180° − a − b`` because ``q2_dh = 90° − q2_abb``,
and its ``q3 = 450° − c − φ − q2`` (DH) gives ``q3_abb = φ + c − 90°``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ._arrays import batch_vectors, unbatch

TWO_PI = 2.0 * np.pi


@dataclass(frozen=True)
class ScrewAxis:
    """A ball-screw drive: joint axis O, crank of length D on the arm, screw hinge H.

    Attributes
    ----------
    crank : float
        D, distance joint axis – crank pin (m).
    hinge : tuple of float
        Position of the screw's fixed hinge relative to the joint axis (m), in the
        arm plane; only its distance E = |OH| enters the triangle.
    lead : float
        Screw lead, m per motor revolution (assumption).
    phi0 : float
        ``q_abb = φ − phi0`` (rad; assumption: centres the joint range on the screw).
    x_min, x_max : float
        Usable screw length (m).
    """

    crank: float
    hinge: tuple[float, float]
    lead: float
    phi0: float
    x_min: float
    x_max: float

    @property
    def hinge_distance(self) -> float:
        """E = |OH| (m)."""
        return float(np.hypot(*self.hinge))

    def length(self, q_abb: np.ndarray) -> np.ndarray:
        """Screw length ``x = √(D² + E² − 2·D·E·cos(q + φ0))`` (law of cosines), m."""
        D, E = self.crank, self.hinge_distance
        return np.sqrt(D * D + E * E - 2.0 * D * E * np.cos(q_abb + self.phi0))

    def angle(self, x: np.ndarray) -> np.ndarray:
        """Joint angle ``q = arccos((D² + E² − x²)/(2DE)) − φ0`` for screw length x (m)."""
        D, E = self.crank, self.hinge_distance
        c = (D * D + E * E - x * x) / (2.0 * D * E)
        return np.arccos(np.clip(c, -1.0, 1.0)) - self.phi0

    def dlength(self, q_abb: np.ndarray) -> np.ndarray:
        """``dx/dq = D·E·sin(q + φ0)/x`` (m/rad)."""
        D, E = self.crank, self.hinge_distance
        return D * E * np.sin(q_abb + self.phi0) / self.length(q_abb)

    @property
    def q_range(self) -> tuple[float, float]:
        """Joint angles (rad, ABB) at the two ends of the screw stroke."""
        lo, hi = self.angle(np.array([self.x_min, self.x_max]))
        return float(lo), float(hi)


@dataclass(frozen=True)
class IRB6Drives:
    """Drive train of the IRB-6: ratios n_i = joint angle per motor angle (thesis' n).

    Attributes
    ----------
    n1, n4, n5 : float
        Gear ratios joint/motor of axes 1, 4, 5 (assumptions: 1/120, 1/100, 1/80).
    screw2, screw3 : ScrewAxis
        Ball screws of axes 2 and 3.
    coupling : float
        Divisor c in ``q5 = n5·(s5 − s4/c)``; ``c = n5/n4`` makes a wrist bend
        of Δq4 turn the roll by −Δq4 (a 1:1 bevel pair) unless motor 5 follows.
        The thesis prints this divisor as n4 (see docs/irb6.md).
    """

    n1: float
    n4: float
    n5: float
    screw2: ScrewAxis
    screw3: ScrewAxis
    coupling: float

    @property
    def screws(self) -> tuple[ScrewAxis, ScrewAxis]:
        return (self.screw2, self.screw3)


_MM = 1e-3
#: Published layout: crank 140 mm, hinge (154.59, 190) mm, screw 133…333 mm.
_CRANK = 140.0 * _MM
_HINGE = (154.59 * _MM, 190.0 * _MM)
_X_MIN, _X_MAX = 133.0 * _MM, 333.0 * _MM


def _centre_phi(q_mid: float) -> float:
    """φ0 that puts joint angle ``q_mid`` at the middle of the triangle angle range."""
    D, E = _CRANK, float(np.hypot(*_HINGE))
    phis = np.arccos((D * D + E * E - np.array([_X_MIN, _X_MAX]) ** 2) / (2 * D * E))
    return float(phis.mean() - q_mid)


#: The drive train used by robolang (all ratios, leads and offsets are assumptions).
DRIVES = IRB6Drives(
    n1=1.0 / 120.0,
    n4=1.0 / 100.0,
    n5=1.0 / 80.0,
    screw2=ScrewAxis(_CRANK, _HINGE, lead=5.0 * _MM, phi0=_centre_phi(0.0),
                     x_min=_X_MIN, x_max=_X_MAX),
    screw3=ScrewAxis(_CRANK, _HINGE, lead=5.0 * _MM, phi0=_centre_phi(np.deg2rad(2.5)),
                     x_min=_X_MIN, x_max=_X_MAX),
    coupling=(1.0 / 80.0) / (1.0 / 100.0),
)

_AXIS_NAMES = ("shoulder (axis 2)", "elbow (axis 3)")


def _raise_stroke(k: int, screw: ScrewAxis, i: int, x: float | None, q: float | None,
                  high: bool) -> None:
    lim = screw.x_max if high else screw.x_min
    word = "above" if high else "below"
    lo, hi = np.degrees(screw.q_range)
    what = (f"length {x * 1e3:.2f} mm is" if x is not None
            else f"angle {np.degrees(q):.2f}° (ABB) needs a length")
    raise InputError(f"ball screw of the {_AXIS_NAMES[k]}: {what} {word} its limit "
                     f"{lim * 1e3:.2f} mm (stroke {screw.x_min * 1e3:.2f}…{screw.x_max * 1e3:.2f}"
                     f" mm, joint {lo:.2f}…{hi:.2f}°; sample {i})")


def _check_screws(x: np.ndarray, drives: IRB6Drives) -> None:
    """Raise InputError if any screw length ``x (N, 2)`` is outside its stroke."""
    for k, screw in enumerate(drives.screws):
        xk = x[:, k]
        bad = (xk < screw.x_min - 1e-12) | (xk > screw.x_max + 1e-12)
        if np.any(bad):
            i = int(np.argmax(bad))
            _raise_stroke(k, screw, i, float(xk[i]), None, bool(xk[i] > screw.x_max))


def _check_angles(q: np.ndarray, drives: IRB6Drives) -> None:
    """Raise InputError if an ABB angle of axis 2 or 3 (``q (N, 5)``) needs a screw
    length outside the stroke. Checked on the angle, not the length: the length is
    periodic in the angle, so far-off angles would alias to valid lengths."""
    for k, screw in enumerate(drives.screws):
        lo, hi = screw.q_range
        qk = q[:, k + 1]
        bad = (qk < lo - 1e-12) | (qk > hi + 1e-12)
        if np.any(bad):
            i = int(np.argmax(bad))
            _raise_stroke(k, screw, i, None, float(qk[i]), bool(qk[i] > hi))


def _screw_zero(screw: ScrewAxis) -> float:
    """x0: screw length at motor angle zero, chosen at q_abb = 0 (assumption)."""
    return float(screw.length(np.float64(0.0)))


def screw_lengths(q_abb, drives: IRB6Drives = DRIVES) -> np.ndarray:
    """Ball-screw lengths of axes 2 and 3 for ABB joint angles.

    Parameters
    ----------
    q_abb : array_like, shape (5,) or (N, 5)
        ABB joint angles, rad.

    Returns
    -------
    x : ndarray, shape (2,) or (N, 2)
        Screw lengths (m), ``x = √(D² + E² − 2DE·cos(q + φ0))``. Not range-checked.
    """
    q, single = batch_vectors(q_abb, 5, "q_abb")
    x = np.column_stack([drives.screw2.length(q[:, 1]), drives.screw3.length(q[:, 2])])
    return unbatch(x, single)


def joint_to_motor(q_abb, drives: IRB6Drives = DRIVES) -> np.ndarray:
    """Motor angles for ABB joint angles.

    ``s1 = q1/n1``, ``s2,3 = 2π·(x − x0)/lead``, ``s4 = q4/n4``, ``s5 = q5/n5 + s4/c``
    (inverse of :func:`motor_to_joint`).

    Parameters
    ----------
    q_abb : array_like, shape (5,) or (N, 5)
        ABB joint angles, rad.

    Returns
    -------
    s : ndarray, shape (5,) or (N, 5)
        Motor angles, rad.

    Raises
    ------
    InputError
        Wrong shape, non-finite values, or a screw length outside its stroke
        (the message names the axis and the limit).
    """
    q, single = batch_vectors(q_abb, 5, "q_abb")
    _check_angles(q, drives)
    x = np.column_stack([drives.screw2.length(q[:, 1]), drives.screw3.length(q[:, 2])])
    s = np.empty_like(q)
    s[:, 0] = q[:, 0] / drives.n1
    for k, screw in enumerate(drives.screws):
        s[:, k + 1] = TWO_PI * (x[:, k] - _screw_zero(screw)) / screw.lead
    s[:, 3] = q[:, 3] / drives.n4
    s[:, 4] = q[:, 4] / drives.n5 + s[:, 3] / drives.coupling
    return unbatch(s, single)


def motor_to_joint(s, drives: IRB6Drives = DRIVES) -> np.ndarray:
    """ABB joint angles for motor angles (thesis §5.3).

    ``q1 = n1·s1``; ``x = lead·s/(2π) + x0``, ``q = arccos((D² + E² − x²)/(2DE)) − φ0``
    for axes 2, 3; ``q4 = n4·s4``; ``q5 = n5·(s5 − s4/c)``.

    Parameters
    ----------
    s : array_like, shape (5,) or (N, 5)
        Motor angles, rad.

    Returns
    -------
    q_abb : ndarray, shape (5,) or (N, 5)

    Raises
    ------
    InputError
        Wrong shape, non-finite values, or a screw outside its stroke.
    """
    sb, single = batch_vectors(s, 5, "s")
    x = np.column_stack([screw.lead * sb[:, k + 1] / TWO_PI + _screw_zero(screw)
                         for k, screw in enumerate(drives.screws)])
    _check_screws(x, drives)
    q = np.empty_like(sb)
    q[:, 0] = drives.n1 * sb[:, 0]
    for k, screw in enumerate(drives.screws):
        q[:, k + 1] = screw.angle(x[:, k])
    q[:, 3] = drives.n4 * sb[:, 3]
    q[:, 4] = drives.n5 * (sb[:, 4] - sb[:, 3] / drives.coupling)
    return unbatch(q, single)


def motor_jacobian(q_abb, drives: IRB6Drives = DRIVES) -> np.ndarray:
    """``∂s/∂q_abb``: motor speeds ``ṡ = J·q̇_abb`` at a configuration.

    Diagonal ``1/n1``, ``2π/lead·dx/dq`` (screws, configuration dependent),
    ``1/n4``, ``1/n5``; the coupling puts ``1/(n4·c)`` at (5, 4).

    Parameters
    ----------
    q_abb : array_like, shape (5,) or (N, 5)

    Returns
    -------
    J : ndarray, shape (5, 5) or (N, 5, 5)
    """
    q, single = batch_vectors(q_abb, 5, "q_abb")
    J = np.zeros((q.shape[0], 5, 5))
    J[:, 0, 0] = 1.0 / drives.n1
    for k, screw in enumerate(drives.screws):
        J[:, k + 1, k + 1] = TWO_PI / screw.lead * screw.dlength(q[:, k + 1])
    J[:, 3, 3] = 1.0 / drives.n4
    J[:, 4, 4] = 1.0 / drives.n5
    J[:, 4, 3] = 1.0 / (drives.n4 * drives.coupling)
    return unbatch(J, single)


def motor_speeds(q_abb, qd_abb, drives: IRB6Drives = DRIVES) -> np.ndarray:
    """Motor speeds ``ṡ = (∂s/∂q)·q̇`` (rad/s), shape (5,) or (N, 5)."""
    q, single = batch_vectors(q_abb, 5, "q_abb")
    qd, _ = batch_vectors(qd_abb, 5, "qd_abb")
    if qd.shape != q.shape:
        raise InputError(f"q_abb and qd_abb must have the same shape, got {q.shape}, {qd.shape}")
    J = motor_jacobian(q, drives)
    return unbatch(np.einsum("nij,nj->ni", J, qd), single)


def reflected_inertia(q_abb, Jm, drives: IRB6Drives = DRIVES) -> np.ndarray:
    """Motor inertias seen at the joints, ``Jᵀ·diag(Jm)·J`` in ABB coordinates (kg·m²).

    Parameters
    ----------
    q_abb : array_like, shape (5,) or (N, 5)
    Jm : array_like, shape (5,)
        Rotor inertias (kg·m²), e.g. :data:`MOTOR_INERTIA`.

    Returns
    -------
    ndarray, shape (5, 5) or (N, 5, 5)
    """
    q, single = batch_vectors(q_abb, 5, "q_abb")
    jm, _ = batch_vectors(Jm, 5, "Jm")
    J = motor_jacobian(q, drives)
    return unbatch(np.einsum("nki,k,nkj->nij", J, jm[0], J), single)


def nominal_ratios(drives: IRB6Drives = DRIVES) -> np.ndarray:
    """Motor/joint ratios ``ds_i/dq_i`` at ``q_abb = 0`` (the G column's magnitudes), (5,)."""
    return np.diagonal(motor_jacobian(np.zeros(5), drives)).copy()


#: Rotor (+ screw) inertias, kg·m²: motors 1–3 fitted with the dynamics
#: (tools/fit_irb6_dynamics.py; motor 3 = motor 2), wrist motors assumed. In the
#: 20-column matrix motors 3 and 4 are lumped into links 3 and 4 (irb6_dynamics).
MOTOR_INERTIA = np.array([1.397291308e-4, 1.552605904e-4, 1.552605904e-4, 3.0e-5, 3.0e-5])
