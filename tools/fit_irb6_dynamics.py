"""Fit the IRB-6's link parameters to the Gosiewski et al. (1984) lumped model.

Run ``python tools/fit_irb6_dynamics.py`` from the repository root: it prints
the fitted ``IRB6_DYN`` literal (paste into robolang/robot/irb6_dynamics.py)
and the table "model vs study" of docs/irb6.md. ``--check`` only verifies that
the literal in the module equals a fresh fit (rtol 1e-4) and exits non-zero if
not.

Method: scipy ``least_squares`` (trust-region reflective, bounds) over 300
workspace samples (:func:`workspace_samples`, seed 1984). Residuals are the
model's inertia entries M11, M12, M13, M22, M33 (kg·m²) and gravity D2, D3
divided by g (kg·m) in the study's coordinates minus the study's values, plus
weak priors (weight 0.1) that pick plausible masses where the data leave a
combination free. M23 is left out: the quoted value contradicts the study's own
M11 and D3 by a factor 2 (robolang/robot/irb6_dynamics.py docstring). Every link
stays physically valid: masses positive, inertia about the centre of mass
``diag(σy+σz, σx+σz, σx+σy)`` with second moments σ ≥ 0, hence positive
(semi)definite and satisfying the triangle inequality by construction.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
from scipy.optimize import least_squares

from robolang.robot import Robot
from robolang.robot import irb6_drives as drives
from robolang.robot.irb6_dynamics import (G_ACC, IRB6_DH, STUDY, model_in_study_coordinates,
                                          study_gravity, study_inertia, workspace_samples)

# ------------------------------------------------------------------ fixed assumptions
M1, C1, SIGMA_Y1 = 35.0, (0.0, -0.25, 0.0), 0.8          # rotating column (no effect on M, g)
M4, C4, I4_BODY = 4.0, (0.0, 0.0, 0.01), (0.012, 0.012, 0.008)   # wrist housing
M5, C5, I5 = 2.0, (0.0, 0.0, 0.08), (0.004, 0.004, 0.002)        # flange + gripper mount
JM4, JM5 = 3.0e-5, 3.0e-5                                          # wrist motors (kg·m²)
# joint-side viscous (N·m·s/rad) and Coulomb (N·m) friction, assumptions
B_JOINT = np.array([8.0, 10.0, 8.0, 1.5, 0.8])
TC_JOINT = np.array([12.0, 15.0, 12.0, 3.0, 1.5])

RATIO = drives.nominal_ratios()                     # |ds/dq| at q_abb = 0
# signs: ds/dq_dh, with q2_dh = 90° − q2_abb, q2+q3 = −q3_abb, q2+q3+q4 = q4_abb − 90°
G_SIGNED = RATIO * np.array([1.0, -1.0, -1.0, 1.0, 1.0])

NAMES = ["I1_vertical", "m2", "cx2", "sx2", "sy2", "sz2", "m3", "cx3", "sx3", "sy3", "sz3",
         "Jm1", "Jm23"]
X0 = np.array([0.8, 15.0, -0.2, 0.3, 0.05, 0.05, 22.0, -0.8, 7.0, 0.1, 0.15, 1.4e-4, 1.6e-4])
LO = np.array([1e-3, 3.0, -0.9, 1e-4, 1e-4, 1e-4, 3.0, -1.6, 1e-4, 1e-4, 1e-4, 1e-6, 1e-6])
HI = np.array([10.0, 60.0, 0.3, 20.0, 5.0, 5.0, 60.0, 0.3, 30.0, 5.0, 5.0, 1e-3, 1e-3])
PRIOR = {"m2": (15.0, 5.0), "m3": (22.0, 7.0), "sy2": (0.05, 0.05), "sz2": (0.05, 0.05),
         "sy3": (0.1, 0.1), "sz3": (0.15, 0.1), "I1_vertical": (0.8, 0.5),
         "Jm1": (1.4e-4, 0.7e-4), "Jm23": (1.6e-4, 0.8e-4)}
PRIOR_WEIGHT = 0.1
GRAVITY_WEIGHT = 10.0   # gravity residuals (kg·m) count 10× an inertia residual (kg·m²)


def _inertia(sx, sy, sz):
    return (sy + sz, sx + sz, sx + sy)


def build_dyn(p: np.ndarray) -> np.ndarray:
    """Parameters → the (5, 15) matrix ``m rx ry rz Ixx Iyy Izz Ixy Iyz Ixz Jm G B Tc+ Tc-``."""
    P = dict(zip(NAMES, p))
    dyn = np.zeros((5, 15))
    # link 1: vertical axis is y1; σx = σz = I/2
    s = P["I1_vertical"] / 2
    dyn[0, :7] = [M1, *C1, *_inertia(s, SIGMA_Y1, s)]
    dyn[1, :7] = [P["m2"], P["cx2"], 0.0, 0.0, *_inertia(P["sx2"], P["sy2"], P["sz2"])]
    # link 3: the arm plus motor 3's reflected inertia as a thin disc about z3
    a3 = P["Jm23"] * RATIO[2] ** 2
    I3 = np.add(_inertia(P["sx3"], P["sy3"], P["sz3"]), (a3 / 2, a3 / 2, a3))
    dyn[2, :7] = [P["m3"], P["cx3"], 0.0, 0.0, *I3]
    # link 4: wrist housing plus motor 4's reflected inertia as a disc about y4 (= −z3)
    a4 = JM4 * RATIO[3] ** 2
    dyn[3, :7] = [M4, *C4, *np.add(I4_BODY, (a4 / 2, a4, a4 / 2))]
    dyn[4, :7] = [M5, *C5, *I5]
    dyn[:, 10] = [P["Jm1"], P["Jm23"], 0.0, 0.0, JM5]
    dyn[:, 11] = G_SIGNED
    dyn[:, 12] = B_JOINT / RATIO ** 2
    dyn[:, 13] = TC_JOINT / RATIO
    dyn[:, 14] = -TC_JOINT / RATIO
    return dyn


def compare(dyn: np.ndarray, n: int = 2000, seed: int = 7):
    """Model and study inertia/gravity in study coordinates over ``n`` workspace samples."""
    qs, q4, q5 = workspace_samples(n, seed)
    M, D = model_in_study_coordinates(Robot(IRB6_DH, dynamics=dyn), qs, q4, q5)
    return qs, M, D


def residuals(p: np.ndarray, samples) -> np.ndarray:
    qs, q4, q5 = samples
    M, D = model_in_study_coordinates(Robot(IRB6_DH, dynamics=build_dyn(p)), qs, q4, q5)
    Ms, Ds = study_inertia(qs), study_gravity(qs)
    iu = ([0, 0, 0, 1, 2], [0, 1, 2, 1, 2])
    r_m = (M[:, iu[0], iu[1]] - Ms[:, iu[0], iu[1]]).ravel()
    r_g = (GRAVITY_WEIGHT * (D[:, 1:] - Ds[:, 1:]) / G_ACC).ravel()
    P = dict(zip(NAMES, p))
    r_p = [PRIOR_WEIGHT * (P[k] - v) / s for k, (v, s) in PRIOR.items()]
    return np.concatenate([r_m / np.sqrt(len(qs)), r_g / np.sqrt(len(qs)), r_p])


def fit() -> tuple[np.ndarray, object]:
    samples = workspace_samples(300)
    res = least_squares(residuals, X0, bounds=(LO, HI), args=(samples,), x_scale="jac",
                        xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=2000)
    return res.x, res


def coefficient_fit(qs, M, D) -> dict[str, float]:
    """Least-squares coefficients of the study's basis functions in the model's M and D."""
    s2, c3, s23 = np.sin(qs[:, 1]), np.cos(qs[:, 2]), np.sin(qs[:, 1] + qs[:, 2])
    one = np.ones_like(s2)
    A = np.column_stack([one, s2 ** 2, s2 * c3, c3 ** 2])
    c11 = np.linalg.lstsq(A, M[:, 0, 0], rcond=None)[0]
    return {"M11_const": c11[0], "M11_s2^2": c11[1], "M11_s2c3": c11[2], "M11_c3^2": c11[3],
            "M22": M[:, 1, 1].mean(), "M23_s23": np.linalg.lstsq(s23[:, None], M[:, 1, 2],
                                                                  rcond=None)[0][0],
            "M33": M[:, 2, 2].mean(),
            "D2_s2": np.linalg.lstsq(np.sin(qs[:, 1])[:, None], D[:, 1], rcond=None)[0][0],
            "D3_c3": np.linalg.lstsq(np.cos(qs[:, 2])[:, None], D[:, 2], rcond=None)[0][0]}


def table(dyn: np.ndarray) -> str:
    """Markdown tables: coefficients (wrist at q4_abb = −90°) and errors over the workspace."""
    qs, M, D = compare(dyn)
    # the study lumps the wrist at the end of the upper arm: compare coefficients with the
    # tool pointing straight down (q4_abb = −90°), where the wrist's centre of mass lies on
    # the vertical through the wrist centre; the error rows below cover every q4_abb
    robot = Robot(IRB6_DH, dynamics=dyn)
    Mw, Dw = model_in_study_coordinates(robot, qs, np.full(len(qs), -np.pi / 2), 0 * qs[:, 0])
    coef = coefficient_fit(qs, Mw, Dw)
    lines = ["| coefficient | study | model (q4_abb = −90°) |", "|---|---|---|"]
    for k, v in STUDY.items():
        lines.append(f"| {k} | {v:.5g} | {coef[k]:.5g} |")
    Ms, Ds = study_inertia(qs), study_gravity(qs)
    Mc = study_inertia(qs, m23_coefficient=2 * STUDY["M23_s23"])
    lines += ["", "| entry | max abs error | RMS error | study max abs | unit |",
              "|---|---|---|---|---|"]
    for (i, j) in [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)]:
        e = M[:, i, j] - Ms[:, i, j]
        lines.append(f"| M{i + 1}{j + 1} | {np.abs(e).max():.4f} | {np.sqrt((e ** 2).mean()):.4f}"
                     f" | {np.abs(Ms[:, i, j]).max():.4f} | kg·m² |")
    e = M[:, 1, 2] - Mc[:, 1, 2]
    lines.append(f"| M23 vs 0.2655·s23 | {np.abs(e).max():.4f} | {np.sqrt((e ** 2).mean()):.4f}"
                 f" | {np.abs(Mc[:, 1, 2]).max():.4f} | kg·m² |")
    for i in (1, 2):
        e = D[:, i] - Ds[:, i]
        lines.append(f"| D{i + 1} | {np.abs(e).max():.4f} | {np.sqrt((e ** 2).mean()):.4f}"
                     f" | {np.abs(Ds[:, i]).max():.4f} | N·m |")
    return "\n".join(lines)


def literal(dyn: np.ndarray) -> str:
    """The matrix as Python source, one link per two lines (inertial data | drive data)."""
    def fmt(vals):
        return ", ".join(f"{v:.10g}" for v in vals)
    rows = [f"    [{fmt(row[:10])},\n     {fmt(row[10:])}]" for row in dyn]
    return "IRB6_DYN = np.array([\n" + ",\n".join(rows) + ",\n])"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true",
                    help="verify the module's literal against a fresh fit")
    args = ap.parse_args(argv)
    p, res = fit()
    dyn = build_dyn(p)
    if args.check:
        from robolang.robot.irb6_dynamics import irb6_dynamics
        ok = np.allclose(irb6_dynamics(), dyn, rtol=1e-4, atol=1e-9)
        print("literal matches the fit" if ok else "literal differs from the fit")
        return 0 if ok else 1
    print(f"# least_squares: {res.message} (nfev {res.nfev}, cost {res.cost:.3e})")
    for k, v in zip(NAMES, p):
        print(f"# {k:12s} {v:.6g}")
    print(literal(dyn))
    print()
    print(table(dyn))
    return 0


if __name__ == "__main__":
    sys.exit(main())
