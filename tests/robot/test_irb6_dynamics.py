"""The IRB-6's fitted dynamics against the Gosiewski et al. (1984) lumped model.

Tolerances (stated in docs/irb6.md, "Dynamics"): over the workspace the model's
M22 and M33 agree with the study to 1e-3 kg·m², M12 = M13 = 0, M11 to 0.3 kg·m²
(1.5 % of its maximum; the rest is the wrist's q4-dependence, which the study
does not have), D2 and D3 to 0.01 N·m; M23 agrees with 0.2655·s23, twice the
quoted coefficient (the value the study's own M11 and D3 imply), to 1e-3.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from robolang.robot import load
from robolang.robot import irb6_drives
from robolang.robot.irb6_dynamics import (G_ACC, STUDY, STUDY_TO_DH_JACOBIAN, irb6_dynamics,
                                          model_in_study_coordinates, study_gravity,
                                          study_inertia, study_to_dh, workspace_samples)

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def robot():
    return load("irb6")


@pytest.fixture(scope="module")
def workspace(robot):
    qs, q4, q5 = workspace_samples(600, seed=11)
    M, D = model_in_study_coordinates(robot, qs, q4, q5)
    return qs, M, D


def test_robot_carries_the_fitted_parameters(robot):
    assert np.array_equal(robot.dyn[:, 5:], irb6_dynamics())


def test_inertia_matches_study_over_workspace(workspace):
    qs, M, _ = workspace
    Ms = study_inertia(qs)
    err = np.abs(M - Ms)
    assert err[:, 0, 0].max() < 0.3
    assert err[:, 1, 1].max() < 1e-3 and err[:, 2, 2].max() < 1e-3
    assert err[:, 0, 1].max() < 1e-9 and err[:, 0, 2].max() < 1e-9
    consistent = study_inertia(qs, m23_coefficient=2 * STUDY["M23_s23"])
    assert np.abs(M[:, 1, 2] - consistent[:, 1, 2]).max() < 1e-3
    # the quoted M23 is missed by its own size: the documented factor of two
    assert np.abs(M[:, 1, 2] - Ms[:, 1, 2]).max() == pytest.approx(STUDY["M23_s23"], rel=0.05)


def test_gravity_matches_study_over_workspace(workspace):
    qs, _, D = workspace
    Ds = study_gravity(qs)
    assert np.abs(D[:, 0]).max() < 1e-9
    assert np.abs(D[:, 1:] - Ds[:, 1:]).max() < 0.01


def test_study_coefficients_with_wrist_lumped(robot):
    """Regress the model on the study's basis with the tool pointing down (q4_abb = −90°)."""
    qs, _, _ = workspace_samples(400, seed=3)
    n = len(qs)
    M, D = model_in_study_coordinates(robot, qs, np.full(n, -np.pi / 2), np.zeros(n))
    s2, c3 = np.sin(qs[:, 1]), np.cos(qs[:, 2])
    A = np.column_stack([np.ones(n), s2 ** 2, s2 * c3, c3 ** 2])
    coef = np.linalg.lstsq(A, M[:, 0, 0], rcond=None)[0]
    study = [STUDY["M11_const"], STUDY["M11_s2^2"], STUDY["M11_s2c3"], STUDY["M11_c3^2"]]
    np.testing.assert_allclose(coef, study, atol=0.2)
    assert coef[2] == pytest.approx(STUDY["M11_s2c3"], abs=0.01)
    np.testing.assert_allclose(D[:, 2] / c3, STUDY["D3_c3"], atol=0.01)
    mask = np.abs(s2) > 0.05
    np.testing.assert_allclose(D[mask, 1] / s2[mask], STUDY["D2_s2"], atol=0.01)


def test_study_angles_agree_with_abb_to_dh():
    from robolang.robot.irb6 import abb_to_dh
    rng = np.random.default_rng(0)
    qs = rng.uniform(-1.5, 1.5, (50, 3))
    q4, q5 = rng.uniform(-1.5, 1.5, 50), rng.uniform(-3, 3, 50)
    q_abb = np.column_stack([qs[:, 0], qs[:, 1], -qs[:, 2], q4, q5])
    np.testing.assert_allclose(study_to_dh(qs, q4, q5), abb_to_dh(q_abb), atol=1e-15)


def test_study_jacobian_is_the_derivative_of_the_angle_map():
    rng = np.random.default_rng(1)
    qs, q4, q5 = rng.uniform(-1, 1, (1, 3)), rng.uniform(-1, 1, 1), rng.uniform(-1, 1, 1)
    h = 1e-6
    J = np.column_stack([(study_to_dh(qs + h * e, q4, q5) - study_to_dh(qs - h * e, q4, q5))[0]
                         / (2 * h) for e in np.eye(3)])
    np.testing.assert_allclose(J, STUDY_TO_DH_JACOBIAN, atol=1e-9)


def test_gravity_is_the_gradient_of_potential_energy(robot):
    """D_s = ∂V/∂q_s with V = Σ m g z_com from forward kinematics (study sign convention)."""
    dyn = irb6_dynamics()
    m, com = dyn[:, 0], dyn[:, 1:4]
    qs, q4, q5 = workspace_samples(5, seed=5)

    def potential(qs_):
        frames = robot.fkine_all(study_to_dh(qs_, q4, q5))[:, 1:-1]       # (N, 5, 4, 4)
        z = np.einsum("nkj,kj->nk", frames[..., 2, :3], com) + frames[..., 2, 3]
        return G_ACC * (z * m).sum(axis=1)

    h = 1e-6
    grad = np.column_stack([(potential(qs + h * e) - potential(qs - h * e)) / (2 * h)
                            for e in np.eye(3)])
    _, D = model_in_study_coordinates(robot, qs, q4, q5)
    np.testing.assert_allclose(D, grad, atol=1e-6)


def test_links_are_physically_valid():
    dyn = irb6_dynamics()
    assert np.all(dyn[:, 0] > 0)
    for row in dyn:
        Ixx, Iyy, Izz, Ixy, Iyz, Ixz = row[4:10]
        I = np.array([[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]])
        w = np.linalg.eigvalsh(I)
        assert w.min() > 0
        assert w[0] + w[1] >= w[2] - 1e-12          # triangle inequality
    assert np.all(dyn[:, 10] >= 0) and np.all(dyn[:, 12] >= 0)
    assert np.all(dyn[:, 13] >= 0) and np.all(dyn[:, 14] <= 0)


def test_gear_column_is_the_drives_nominal_ratio():
    np.testing.assert_allclose(np.abs(irb6_dynamics()[:, 11]), irb6_drives.nominal_ratios(),
                               rtol=1e-9)


_ROBOT = load("irb6")


@settings(max_examples=40, deadline=None)
@given(arrays(np.float64, 5, elements=st.floats(-np.pi, np.pi)), st.booleans())
def test_inertia_symmetric_positive_definite(q, armature):
    M = _ROBOT.inertia(q, armature=armature)
    np.testing.assert_allclose(M, M.T, atol=1e-12)
    assert np.linalg.eigvalsh(M).min() > 1e-4


def test_literal_reproduces_the_fit():
    pytest.importorskip("scipy",
                        reason="the fit script needs scipy (tools/, not a runtime dependency)")
    spec = importlib.util.spec_from_file_location("fit_irb6_dynamics",
                                                  ROOT / "tools" / "fit_irb6_dynamics.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["fit_irb6_dynamics"] = mod
    spec.loader.exec_module(mod)
    p, _ = mod.fit()
    np.testing.assert_allclose(irb6_dynamics(), mod.build_dyn(p), rtol=1e-4, atol=1e-9)


def test_motor_inertias_match_the_drive_data():
    dyn = irb6_dynamics()
    np.testing.assert_allclose(dyn[[0, 1, 4], 10], irb6_drives.MOTOR_INERTIA[[0, 1, 4]], rtol=1e-9)
    # motors 3 and 4 act on absolute angles: lumped into links 3 and 4, not on the DH diagonal
    assert dyn[2, 10] == 0 and dyn[3, 10] == 0


def test_dh_table_is_the_robots():
    from robolang.robot.irb6 import dh_table
    from robolang.robot.irb6_dynamics import IRB6_DH
    np.testing.assert_array_equal(IRB6_DH, dh_table())
