"""Built-in robot models other than the IRB-6.

Puma 560 and the Stanford arm carry exactly the DH and dynamic parameters of
Corke's Robotics Toolbox (``roboticstoolbox.models.DH.Puma560`` and
``…Stanford``, release 1.x), so every figure can be compared with it. Speed and
torque limits are not in the Toolbox; the values here are assumptions (see
docs/irb6.md, "Other models").
"""

from __future__ import annotations

import numpy as np

from .robot import Robot

_PI2 = np.pi / 2

# α a θ d σ m rx ry rz Ixx Iyy Izz Ixy Iyz Ixz Jm G B Tc+ Tc-
PUMA560_DYN = np.array([
    [_PI2, 0.0, 0.0, 0.6718299999999999, 0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.35, 0.0, 0.0, 0.0, 0.0,
     0.0002, -62.6111, 0.00148, 0.395, -0.435],
    [0.0, 0.4318, 0.0, 0.0, 0, 17.4, -0.3638, 0.006, 0.2275, 0.13, 0.524, 0.539, 0.0, 0.0, 0.0,
     0.0002, 107.815, 0.000817, 0.126, -0.071],
    [-_PI2, 0.0203, 0.0, 0.15005, 0, 4.8, -0.0203, -0.0141, 0.07, 0.066, 0.086, 0.0125, 0.0, 0.0,
     0.0, 0.0002, -53.7063, 0.00138, 0.132, -0.105],
    [_PI2, 0.0, 0.0, 0.4318, 0, 0.82, 0.0, 0.019, 0.0, 0.0018, 0.0013, 0.0018, 0.0, 0.0, 0.0,
     3.3e-05, 76.0364, 7.12e-05, 0.0112, -0.0169],
    [-_PI2, 0.0, 0.0, 0.0, 0, 0.34, 0.0, 0.0, 0.0, 0.0003, 0.0004, 0.0003, 0.0, 0.0, 0.0,
     3.3e-05, 71.923, 8.26e-05, 0.00926, -0.0145],
    [0.0, 0.0, 0.0, 0.0, 0, 0.09, 0.0, 0.0, 0.032, 0.00015, 0.00015, 4e-05, 0.0, 0.0, 0.0,
     3.3e-05, 76.686, 3.67e-05, 0.00396, -0.0105],
])

PUMA560_QLIM = np.deg2rad([[-160.0, -45.0, -225.0, -110.0, -100.0, -266.0],
                           [160.0, 225.0, 45.0, 170.0, 100.0, 266.0]])

STANFORD_DYN = np.array([
    [-_PI2, 0.0, 0.0, 0.412, 0, 9.29, 0.0, 0.0175, -0.1105, 0.276, 0.255, 0.071, 0.0, 0.0, 0.0,
     0.953, 1.0, 0.0, 0.0, 0.0],
    [_PI2, 0.0, 0.0, 0.154, 0, 5.01, 0.0, -1.054, 0.0, 0.108, 0.018, 0.1, 0.0, 0.0, 0.0,
     2.193, 1.0, 0.0, 0.0, 0.0],
    [0.0, 0.0203, -_PI2, 0.0, 1, 4.25, 0.0, 0.0, -6.447, 2.51, 2.51, 0.006, 0.0, 0.0, 0.0,
     0.782, 1.0, 0.0, 0.0, 0.0],
    [-_PI2, 0.0, 0.0, 0.0, 0, 1.08, 0.0, 0.092, -0.054, 0.002, 0.001, 0.001, 0.0, 0.0, 0.0,
     0.106, 1.0, 0.0, 0.0, 0.0],
    [_PI2, 0.0, 0.0, 0.0, 0, 0.63, 0.0, 0.566, 0.003, 0.003, 0.0004, 0.0, 0.0, 0.0, 0.0,
     0.097, 1.0, 0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, 0.0, 0, 0.51, 0.0, 0.0, 1.554, 0.013, 0.013, 0.0003, 0.0, 0.0, 0.0,
     0.02, 1.0, 0.0, 0.0, 0.0],
])

STANFORD_QLIM = np.array([[-np.deg2rad(170), -np.deg2rad(170), 12 * 0.0254, -np.deg2rad(170),
                           -np.deg2rad(90), -np.deg2rad(170)],
                          [np.deg2rad(170), np.deg2rad(170), 50 * 0.0254, np.deg2rad(170),
                           np.deg2rad(90), np.deg2rad(170)]])


def puma560() -> Robot:
    """The Unimation Puma 560 with the Robotics Toolbox's parameters.

    Speed limits (assumed): 4.4 rad/s (≈250°/s) on axes 1–3, 5.5 rad/s on 4–6;
    accelerations 10 and 20 rad/s²; joint torque limits from the motors' peak
    torques times the gear ratios (Armstrong et al. 1986 motor data, rounded).
    """
    return Robot.from_dyn(
        PUMA560_DYN, name="puma560",
        names=("waist", "shoulder", "elbow", "wrist 1", "wrist 2", "wrist 3"),
        qlim=PUMA560_QLIM,
        qd_max=[4.4, 4.4, 4.4, 5.5, 5.5, 5.5],
        qdd_max=[10.0, 10.0, 10.0, 20.0, 20.0, 20.0],
        tau_max=[97.6, 186.4, 89.4, 24.2, 20.1, 21.3])


def stanford() -> Robot:
    """The Stanford arm (RRPRRR) with the Robotics Toolbox's parameters.

    Speed and torque limits are assumptions: 2 rad/s and 0.5 m/s, 5 rad/s² and
    2 m/s², 200/200/300 (N) /50/20/20 N·m.
    """
    return Robot.from_dyn(
        STANFORD_DYN, name="stanford",
        names=("waist", "shoulder", "reach", "wrist 1", "wrist 2", "wrist 3"),
        qlim=STANFORD_QLIM,
        qd_max=[2.0, 2.0, 0.5, 2.0, 2.0, 2.0],
        qdd_max=[5.0, 5.0, 2.0, 5.0, 5.0, 5.0],
        tau_max=[200.0, 200.0, 300.0, 50.0, 20.0, 20.0])
