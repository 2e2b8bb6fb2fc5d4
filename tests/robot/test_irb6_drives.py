"""IRB-6 joint ↔ motor maps: exact inverses, screw strokes, Jacobian, thesis formulas."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from robolang.errors import InputError
from robolang.robot import load
from robolang.robot.irb6 import abb_to_dh
from robolang.robot.irb6_drives import (DRIVES, joint_to_motor, motor_jacobian, motor_speeds,
                                        motor_to_joint, nominal_ratios, reflected_inertia,
                                        screw_lengths)

QLIM = load("irb6").qlim          # ABB angles, rad


def _inside(u: np.ndarray) -> np.ndarray:
    """Map u ∈ [0, 1]^5 into the robot's joint-limit box (ABB angles)."""
    return QLIM[0] + u * (QLIM[1] - QLIM[0])


unit = arrays(np.float64, (7, 5), elements=st.floats(0.0, 1.0))


@settings(max_examples=60, deadline=None)
@given(unit)
def test_joint_motor_round_trip(u):
    q = _inside(u)
    s = joint_to_motor(q)
    np.testing.assert_allclose(motor_to_joint(s), q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(joint_to_motor(motor_to_joint(s)), s, rtol=1e-12, atol=1e-9)


def test_single_sample_shape():
    q = _inside(np.full(5, 0.3))
    assert joint_to_motor(q).shape == (5,) and motor_to_joint(joint_to_motor(q)).shape == (5,)
    assert screw_lengths(q).shape == (2,) and motor_jacobian(q).shape == (5, 5)


def test_joint_range_stays_inside_screw_strokes():
    corners = np.array(np.meshgrid(*QLIM.T, indexing="ij")).reshape(5, -1).T
    grid = np.linspace(QLIM[0], QLIM[1], 201)
    for q in (corners, grid):
        x = screw_lengths(q)
        for k, screw in enumerate(DRIVES.screws):
            assert x[:, k].min() >= screw.x_min and x[:, k].max() <= screw.x_max
        joint_to_motor(q)   # does not raise
    # the strokes reach past the limits on both sides
    for k, screw in enumerate(DRIVES.screws):
        lo, hi = screw.q_range
        assert lo < QLIM[0, k + 1] and hi > QLIM[1, k + 1]


def test_published_stroke_is_133_to_333_mm():
    for screw in DRIVES.screws:
        assert (screw.x_min, screw.x_max) == pytest.approx((0.133, 0.333))
        assert screw.crank == pytest.approx(0.140)
        assert screw.hinge == pytest.approx((0.15459, 0.190))


@pytest.mark.parametrize("axis, angle, limit", [(1, 60.0, "333.00"), (1, -60.0, "133.00"),
                                                (2, 60.0, "333.00"), (2, -55.0, "133.00"),
                                                (1, 290.0, "333.00"), (2, -300.0, "133.00")])
def test_screw_out_of_stroke_is_an_input_error(axis, angle, limit):
    q = np.zeros((3, 5))
    q[1, axis] = np.deg2rad(angle)
    with pytest.raises(InputError, match=rf"axis {axis + 1}.*{limit} mm") as exc:
        joint_to_motor(q)
    assert "sample 1" in str(exc.value)
    s = np.zeros(5)
    s[axis] = np.sign(angle) * 2 * np.pi * 0.2 / DRIVES.screws[axis - 1].lead   # 200 mm of stroke
    with pytest.raises(InputError, match=rf"axis {axis + 1}"):
        motor_to_joint(s)


@pytest.mark.parametrize("bad", [np.zeros(4), np.zeros((2, 6)), np.full(5, np.nan), "x"])
def test_bad_input_is_an_input_error(bad):
    with pytest.raises(InputError):
        joint_to_motor(bad)
    with pytest.raises(InputError):
        motor_to_joint(bad)


def test_jacobian_is_the_derivative_of_joint_to_motor():
    rng = np.random.default_rng(4)
    q = _inside(rng.uniform(0.05, 0.95, (20, 5)))
    h = 1e-6
    fd = np.stack([(joint_to_motor(q + h * e) - joint_to_motor(q - h * e)) / (2 * h)
                   for e in np.eye(5)], axis=-1)
    np.testing.assert_allclose(motor_jacobian(q), fd, rtol=1e-6, atol=1e-6)


def test_motor_speeds_at_the_speed_limits_are_a_few_thousand_rpm():
    robot = load("irb6")
    q = _inside(np.random.default_rng(5).uniform(0, 1, (200, 5)))
    for k in range(5):
        qd = np.zeros_like(q)
        qd[:, k] = robot.qd_max[k]
        rpm = np.abs(motor_speeds(q, qd)) * 60 / (2 * np.pi)
        assert 1000 < rpm[:, k].max() < 5000, (k, rpm[:, k].max())


def test_reflected_inertia_is_symmetric_psd_and_diagonal_for_screws():
    q = _inside(np.random.default_rng(6).uniform(0, 1, (10, 5)))
    Jm = np.array([1e-4, 2e-4, 2e-4, 3e-5, 3e-5])
    R = reflected_inertia(q, Jm)
    np.testing.assert_allclose(R, np.swapaxes(R, 1, 2), atol=1e-15)
    assert np.linalg.eigvalsh(R).min() >= -1e-12
    J = motor_jacobian(q)
    np.testing.assert_allclose(R[:, 1, 1], Jm[1] * J[:, 1, 1] ** 2)
    assert np.all(R[:, 1, 2] == 0) and np.all(R[:, 0, 1] == 0)


def test_thesis_formulas_in_dh_angles():
    """Thesis §5.3: q2 = 270° − a − b − φ2, q3 = 450° − c − φ3 − q2 (DH degrees),
    with a + b = 180° − φ0₂ and c = 90° − φ0₃; q1 = n1·s1; q5 = n5·(s5 − s4/c45)."""
    rng = np.random.default_rng(7)
    s = joint_to_motor(_inside(rng.uniform(0, 1, (30, 5))))
    q_dh = abb_to_dh(motor_to_joint(s))
    phi = []
    for k, screw in enumerate(DRIVES.screws):
        x = screw.lead * s[:, k + 1] / (2 * np.pi) + screw.length(np.float64(0.0))
        D, E = screw.crank, screw.hinge_distance
        phi.append(np.degrees(np.arccos((D * D + E * E - x * x) / (2 * D * E))))
    ab = 180.0 - np.degrees(DRIVES.screw2.phi0)
    c = 90.0 - np.degrees(DRIVES.screw3.phi0)
    q2 = 270.0 - ab - phi[0]
    q3 = 450.0 - c - phi[1] - q2
    np.testing.assert_allclose(np.degrees(q_dh[:, 1]), q2, atol=1e-9)
    np.testing.assert_allclose(np.degrees(q_dh[:, 2]), q3 - 360.0, atol=1e-9)
    np.testing.assert_allclose(q_dh[:, 0], DRIVES.n1 * s[:, 0], atol=1e-12)
    np.testing.assert_allclose(q_dh[:, 4], DRIVES.n5 * (s[:, 4] - s[:, 3] / DRIVES.coupling),
                               atol=1e-12)


def test_wrist_coupling_roll_follows_bend_unless_motor5_turns():
    q0 = np.zeros(5)
    s = joint_to_motor(q0)
    s[3] += 0.5 / DRIVES.n4           # bend the wrist by 0.5 rad with motor 5 held
    q = motor_to_joint(s)
    assert q[3] == pytest.approx(0.5)
    assert q[4] == pytest.approx(-0.5)   # a 1:1 bevel pair turns the roll back


def test_nominal_ratios():
    r = nominal_ratios()
    assert r[0] == pytest.approx(120.0) and r[3] == pytest.approx(100.0)
    assert r[4] == pytest.approx(80.0)
    assert 150 < r[1] < 200 and 150 < r[2] < 200
