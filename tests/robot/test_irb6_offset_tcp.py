"""The IRB-6 with a tool centre point off the tool axis (docs/irb6.md, "A tool centre point
off the tool axis"): the waist angle in closed form, checked against the robot's own
numerical forward kinematics (the DH chain with the tool transform Tr(dx, dy, d)·Rz(φ))
and against values derived by hand."""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from robolang.errors import UnreachableError
from robolang.motion import CartesianRequest, compute
from robolang.robot import from_arrays
from robolang.robot.irb6 import IRB6, QLIM_ABB_DEG, abb_to_dh, dh_to_abb


def robot(dx, dy, dz=0.1, roll=0.0):
    return IRB6(tcp=dz, tcp_xy=(dx, dy), tool_roll=roll, dynamics=np.zeros((5, 15)))


def test_tool_transform_is_the_offset():
    r = robot(0.03, -0.02, 0.1)
    assert np.allclose(r.tool[:3, 3], [0.03, -0.02, 0.195]) and np.allclose(r.tool[:3, :3],
                                                                            np.eye(3))


def test_waist_angle_by_hand():
    # the TCP at (0.8, 0, 1.0), 50 mm along y5: at t5 = 0 y5 is the arm plane's normal, so
    # p⊥ = dy·cos t5 = 0.05 and the waist turns back by asin(0.05/0.8)
    r = robot(0.0, 0.05)
    q = r.ikine(r.target_to_pose(np.array([0.8, 0.0, 1.0]), math.radians(-30), 0.0))
    assert q[0] == pytest.approx(-math.asin(0.05 / 0.8), abs=1e-12)
    # at t5 = 90° it is dx that leaves the plane: p⊥ = dx·sin t5
    r = robot(0.04, 0.0)
    q = r.ikine(r.target_to_pose(np.array([0.6, 0.6, 1.0]), 0.0, math.pi / 2))
    assert q[0] == pytest.approx(math.pi / 4 - math.asin(0.04 / math.hypot(0.6, 0.6)),
                                 abs=1e-12)
    # the wrist centre (the flange robot's frame 5, FK without the tool) then lies in the
    # vertical plane through the base axis at q1
    w = np.asarray(IRB6(tcp=-0.095, dynamics=np.zeros((5, 15))).fkine(q))[:3, 3]
    assert abs(-math.sin(q[0]) * w[0] + math.cos(q[0]) * w[1]) < 1e-12


def test_target_closer_to_the_axis_than_the_offset_is_refused():
    r = robot(0.0, 0.1)
    with pytest.raises(UnreachableError) as e:
        r.target_to_pose(np.array([0.05, 0.0, 1.0]), 0.0, 0.0)
    msg = str(e.value)
    assert "50.0 mm from the base axis" in msg and "(100.0 mm" in msg


@settings(max_examples=150, deadline=None)
@given(st.floats(-0.15, 0.15), st.floats(-0.15, 0.15), st.floats(-0.05, 0.3),
       st.floats(-1.5, 1.5), st.floats(-0.9, 0.9), st.floats(-0.9, 0.9),
       st.floats(-1.5, 1.5), st.floats(-3.0, 3.0), st.floats(-np.pi, np.pi))
def test_round_trip_target_ik_fkine(dx, dy, dz, a1, a2, a3, t4, t5, roll):
    # a reachable target: the TCP of random ABB angles inside the limits, read back as a
    # target with the robot's own numerical FK; then target -> pose -> IK -> FK -> target
    r = robot(dx, dy, dz, roll)
    q_abb = np.array([a1, a2 * math.radians(40), a3 * math.radians(40), t4, t5])
    T_true = np.asarray(r.fkine(abb_to_dh(q_abb)))
    p = T_true[:3, 3]
    perp = dx * math.sin(t5) + dy * math.cos(t5)
    assume(math.hypot(p[0], p[1]) > abs(perp) + 0.05)
    # the wrist centre in front of the base axis, away from the shoulder singularity
    T = r.target_to_pose(p, t4, t5)
    assert np.allclose(T, T_true, atol=1e-9)
    q = r.ikine(T, q0=abb_to_dh(q_abb))
    F = np.asarray(r.fkine(q))
    a = dh_to_abb(q)
    assert np.allclose(F[:3, 3], p, atol=1e-9)
    assert abs(a[3] - t4) < 1e-9
    assert abs((a[4] - t5 + math.pi) % (2 * math.pi) - math.pi) < 1e-9
    assert np.allclose(F, T, atol=1e-9)


def test_batch_ik_equals_single_and_travels(irb6=None):
    r = robot(0.02, 0.03, 0.05)
    rng = np.random.default_rng(3)
    lo, hi = np.radians(QLIM_ABB_DEG) * 0.8
    q_abb = rng.uniform(lo, hi, size=(20, 5))
    T = np.asarray(r.fkine(abb_to_dh(q_abb)))
    qb = r.ikine(T, q0=abb_to_dh(q_abb[0]))
    assert np.allclose(np.asarray(r.fkine(qb)), T, atol=1e-9)
    back = from_arrays(*r.to_arrays())
    assert back.tcp_xy == pytest.approx((0.02, 0.03)) and back.fingerprint() == r.fingerprint()


def test_cartesian_line_with_an_offset_tcp_stays_on_the_line():
    # a CPOS of 200 mm sideways with t5 turning 60°: the orientations between the ends are
    # projected into the arm plane; the TCP still runs on the straight line
    r = IRB6(tcp=0.1, tcp_xy=(0.03, 0.04))
    A = r.target_to_pose(np.array([0.8, -0.1, 0.9]), math.radians(-60), 0.0)
    B = r.target_to_pose(np.array([0.8, 0.1, 0.9]), math.radians(-60), math.radians(60))
    q0 = r.ikine(A)
    tr = compute(r, CartesianRequest(np.stack([A, B]), [2.0], q0))
    p = np.asarray(r.fkine(tr.q))[:, :3, 3]
    assert np.all(np.abs(p[:, 0] - 0.8) < 1e-6) and np.all(np.abs(p[:, 2] - 0.9) < 1e-6)
