"""Dynamic parameters of the ABB IRB-6, fitted to the only published lumped model.

No per-link data of the IRB-6 is published. Kosicki (2018, *Odsprzęganie
wejściowo-wyjściowe …*, engineering thesis, Wrocław University of Technology,
§2.2; public repository ``Wojtascythe/Odsprz-ganie-wej-ciowo-wyj-ciowe-IRB6``,
``inzynierku/main.tex``) quotes a lumped model of axes 1–3 from A. Gosiewski
et al., *Badanie własności dynamicznych oraz projekt regulacji nadążnej dla
robotów IRb-6 oraz IRb-60*, Raport IA Politechniki Warszawskiej, 1984::

    M11 = 5.66 + 6.56125·s2² − 0.531·s2·c3 + 10.9·c3²     M12 = M13 = 0
    M22 = 11.18525     M23 = 0.13275·s23     M33 = 15.524      (kg·m²)
    D1 = 0     D2 = −145·sin q2     D3 = −5.7879·cos q3         (N·m)

with ``M(q)·q̈ + C(q, q̇)·q̇ + D(q) = u`` (so ``D = ∂V/∂q``, the torque that
holds the arm). Its angles (deduced from the formulas, docs/irb6.md
"Dynamics"): ``q2`` is the lower arm's tilt from the vertical, forward positive
(``= q2_abb``); ``q3`` the upper arm's elevation above the horizontal
(``= −q3_abb``), absolute because of the parallelogram; ``s23 = sin(q2 + q3)``.
M22 and M33 include the reflected inertia of the ball-screw drives (both exceed
the rigid-body part by the same 4.624 kg·m²). The quoted M23 is half of what
the study's own M11 cross term and D3 imply for any rigid-body model
(``2·a2·Σm·r = 0.531`` and ``g·Σm·r = 5.7879`` give ``Σm·r = 0.590`` kg·m and
``M23 = a2·Σm·r·s23 = 0.2655·s23``); the fit follows M11 and D3.

The parameters below (:data:`IRB6_DYN`) were fitted by
``python tools/fit_irb6_dynamics.py`` (scipy least squares over the workspace,
physically valid links, weak priors on masses); ``docs/irb6.md`` has the table
model vs study. Assumptions: link 1's mass and centre of mass (they do not enter
the dynamics), links 4 and 5 (wrist 4 kg, flange 2 kg), the gear ratios and
motor inertias (drive data in :mod:`robolang.robot.irb6_drives`), friction.

Where the drive inertias go: the Robot adds ``G²·Jm`` on the diagonal in **DH**
coordinates; that is right for motors 1, 2 and 5, but motors 3 and 4 turn the
absolute angles ``q3_abb`` and ``q4_abb`` (``q3_dh = q2_abb − q3_abb − 90°``),
so a DH armature there would couple the lower arm to motor 3. Their reflected
inertias are therefore lumped into link 3 and link 4 as thin discs about the
axis of that absolute rotation (link 3: ``Izz += A``, ``Ixx = Iyy += A/2``;
link 4: ``Iyy += A``, ``Ixx = Izz += A/2``), which is exact for the inertia in
the arm plane, and ``Jm`` is 0 in those two rows (``G`` stays, for friction).
The parallelogram rod's inertia is lumped into links 2 and 3 (the fit is on the
sum; a rigid rod parallel to the lower arm adds terms of exactly the same form).
"""

from __future__ import annotations

import numpy as np

from ._arrays import batch_vectors
from .constants import GRAVITY

#: Standard DH table of the IRB-6 (docs/irb6.md): α a θ d, SI units.
IRB6_DH = np.array([
    [np.pi / 2, 0.0, 0.0, 0.700],
    [0.0, 0.450, 0.0, 0.0],
    [0.0, 0.670, 0.0, 0.0],
    [-np.pi / 2, 0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, 0.0],
])

#: Magnitude of gravity, m/s² (:data:`robolang.robot.constants.GRAVITY`).
G_ACC = -GRAVITY[2]

# ---------------------------------------------------------------------------- study
#: Coefficients of the Gosiewski et al. (1984) model as quoted by Kosicki (2018).
STUDY = {
    "M11_const": 5.66, "M11_s2^2": 6.56125, "M11_s2c3": -0.531, "M11_c3^2": 10.9,
    "M22": 11.18525, "M23_s23": 0.13275, "M33": 15.524,
    "D2_s2": -145.0, "D3_c3": -5.7879,
}

#: ∂q_dh/∂(q1, q2_study, q3_study) with q4_abb and q5 held (constant: the maps are affine).
STUDY_TO_DH_JACOBIAN = np.array([
    [1.0, 0.0, 0.0],
    [0.0, -1.0, 0.0],
    [0.0, 1.0, 1.0],
    [0.0, 0.0, -1.0],
    [0.0, 0.0, 0.0],
])


def study_to_dh(q_study, q4_abb, q5) -> np.ndarray:
    """DH joint angles for the study's angles plus the wrist's ABB angles.

    ``q2_dh = 90° − q2s``, ``q3_dh = q2s + q3s − 90°``, ``q4_dh = q4_abb − 90° − q3s``
    (from ``q2s = q2_abb``, ``q3s = −q3_abb`` and the ABB↔DH maps, docs/irb6.md).

    Parameters
    ----------
    q_study : array_like, shape (N, 3)
        ``q1, q2s, q3s`` (rad).
    q4_abb, q5 : array_like, shape (N,)

    Returns
    -------
    q : ndarray, shape (N, 5)
    """
    qs, _ = batch_vectors(q_study, 3, "q_study")
    q1, q2s, q3s = qs.T
    return np.column_stack([q1, np.pi / 2 - q2s, q2s + q3s - np.pi / 2,
                            np.asarray(q4_abb) - np.pi / 2 - q3s, np.asarray(q5) + 0 * q1])


def study_inertia(q_study, *, m23_coefficient: float | None = None) -> np.ndarray:
    """The study's inertia matrix ``M(q)``, shape (N, 3, 3) (kg·m²).

    ``m23_coefficient`` replaces the quoted 0.13275 (e.g. the consistent 0.2655).
    """
    qs, _ = batch_vectors(q_study, 3, "q_study")
    s2, c3, s23 = np.sin(qs[:, 1]), np.cos(qs[:, 2]), np.sin(qs[:, 1] + qs[:, 2])
    k23 = STUDY["M23_s23"] if m23_coefficient is None else m23_coefficient
    M = np.zeros((qs.shape[0], 3, 3))
    M[:, 0, 0] = (STUDY["M11_const"] + STUDY["M11_s2^2"] * s2 ** 2 + STUDY["M11_s2c3"] * s2 * c3
                  + STUDY["M11_c3^2"] * c3 ** 2)
    M[:, 1, 1] = STUDY["M22"]
    M[:, 2, 2] = STUDY["M33"]
    M[:, 1, 2] = M[:, 2, 1] = k23 * s23
    return M


def study_gravity(q_study) -> np.ndarray:
    """The study's gravity torques ``D(q)``, shape (N, 3) (N·m)."""
    qs, _ = batch_vectors(q_study, 3, "q_study")
    return np.column_stack([np.zeros(qs.shape[0]), STUDY["D2_s2"] * np.sin(qs[:, 1]),
                            STUDY["D3_c3"] * np.cos(qs[:, 2])])


def to_study(M_dh: np.ndarray, g_dh: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Transform DH inertia ``(N,5,5)`` and gravity ``(N,5)`` to the study's coordinates.

    ``M_s = Jᵀ·M_dh·J`` and ``D_s = Jᵀ·g_dh`` with ``J = ∂q_dh/∂q_s``
    (:data:`STUDY_TO_DH_JACOBIAN`; virtual work), shapes (N, 3, 3) and (N, 3).
    """
    J = STUDY_TO_DH_JACOBIAN
    return J.T @ M_dh @ J, g_dh @ J


def workspace_samples(n: int, seed: int = 1984) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Random configurations over the workspace the study covers, for fitting and checks.

    ``q2s = q2_abb ∈ [−45°, 45°]``, ``q3s = −q3_abb ∈ [−48°, 43°]`` (the screw
    strokes of :mod:`irb6_drives`), ``q4_abb ∈ [−90°, 90°]``, ``q1, q5`` anywhere.

    Returns
    -------
    q_study : (n, 3), q4_abb : (n,), q5 : (n,)
    """
    rng = np.random.default_rng(seed)
    d = np.deg2rad
    qs = np.column_stack([rng.uniform(-np.pi, np.pi, n), rng.uniform(d(-45), d(45), n),
                          rng.uniform(d(-48), d(43), n)])
    return qs, rng.uniform(d(-90), d(90), n), rng.uniform(-np.pi, np.pi, n)


def model_in_study_coordinates(robot, q_study, q4_abb, q5) -> tuple[np.ndarray, np.ndarray]:
    """A robot's inertia (with armature) and gravity in the study's coordinates.

    Parameters
    ----------
    robot : Robot
        Anything with ``inertia(q, armature=True)`` and ``gravload(q)`` on DH angles.
    q_study : (N, 3); q4_abb, q5 : (N,)

    Returns
    -------
    M_s : (N, 3, 3), D_s : (N, 3)
    """
    q = study_to_dh(q_study, q4_abb, q5)
    return to_study(robot.inertia(q, armature=True), robot.gravload(q))


# ---------------------------------------------------------------------------- parameters
# Fitted by tools/fit_irb6_dynamics.py; regenerate with
# `PYTHONPATH=. python tools/fit_irb6_dynamics.py` (`--check` compares with this literal).
# m rx ry rz Ixx Iyy Izz Ixy Iyz Ixz Jm G B Tc+ Tc-
IRB6_DYN = np.array([
    [35, 0, -0.25, 0, 1.199520144, 0.7990402877, 1.199520144, 0, 0, 0,
     0.0001397291308, 120, 0.0005555555556, 0.1, -0.1],
    [15.00000014, -0.3046109392, 0, 0, 0.1000474292, 0.7082585185, 0.7083251419, 0, 0, 0,
     0.0001552605904, -170.0509671, 0.000345813376, 0.08820884854, -0.08820884854],
    [21.99999989, -0.8795542111, 0, 0, 2.535729882, 9.629071106, 11.86487777, 0, 0, 0,
     0, -171.6220534, 0.0002716087765, 0.06992108392, -0.06992108392],
    [4, 0, 0, 0.01, 0.162, 0.312, 0.158, 0, 0, 0,
     0, 100, 0.00015, 0.03, -0.03],
    [2, 0, 0, 0.08, 0.004, 0.004, 0.002, 0, 0, 0,
     3e-05, 80, 0.000125, 0.01875, -0.01875],
])


def irb6_dynamics() -> np.ndarray:
    """The IRB-6's dynamic parameters, shape (5, 15).

    Columns ``m rx ry rz Ixx Iyy Izz Ixy Iyz Ixz Jm G B Tc+ Tc-`` of the
    20-column matrix (SI; centre of mass and inertia about it in the DH link
    frames; Jm, B, Tc± on the motor side, G motor/joint). A fresh copy.
    """
    return np.array(IRB6_DYN, dtype=float)
