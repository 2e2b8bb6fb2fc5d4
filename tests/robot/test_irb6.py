"""The IRB-6: ABB angles, DH conventions, closed-form IK, targets and limits."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from robolang.errors import InputError, UnreachableError
from robolang.robot import load
from robolang.robot.irb6 import IRB6, abb_to_dh, dh_to_abb, pose_to_target, target_to_pose
from robolang.robot.dh import rotx, rotz
from tests.robot.helpers import random_q
from tests.thesis import TARGETS as THESIS_TARGETS  # x y z (mm), t4 t5 (ABB degrees)

abb = arrays(np.float64, (5,), elements=st.floats(-10, 10, allow_nan=False))


@pytest.fixture(scope="module")
def irb6():
    return load("irb6")


@given(abb)
@settings(max_examples=200, deadline=None)
def test_abb_dh_maps_are_exact_inverses(a):
    assert np.allclose(dh_to_abb(abb_to_dh(a)), a, rtol=0, atol=1e-13)
    assert np.allclose(abb_to_dh(dh_to_abb(a)), a, rtol=0, atol=1e-13)


def test_abb_angles_are_absolute(irb6):
    """a2 tilts the lower arm from vertical, a3 lowers the upper arm, a4 is the tool elevation."""
    rng = np.random.default_rng(0)
    a = np.radians(rng.uniform(-30, 30, (50, 5)))
    frames = irb6.fkine_all(abb_to_dh(a))
    elbow = frames[:, 2, :3, 3] - frames[:, 1, :3, 3]
    upper = frames[:, 3, :3, 3] - frames[:, 2, :3, 3]
    tool = frames[:, -1, :3, 2]
    er = np.stack([np.cos(a[:, 0]), np.sin(a[:, 0]), 0 * a[:, 0]], 1)

    def elev(v):
        return np.arctan2(v[:, 2], np.einsum("ij,ij->i", v, er))

    assert np.allclose(elev(elbow), np.pi / 2 - a[:, 1])
    assert np.allclose(elev(upper), -a[:, 2])
    assert np.allclose(elev(tool), a[:, 3])
    # moving a2 alone leaves the upper arm's and the tool's absolute angles unchanged
    b = a.copy()
    b[:, 1] += 0.1
    fb = irb6.fkine_all(abb_to_dh(b))
    assert np.allclose(elev(fb[:, 3, :3, 3] - fb[:, 2, :3, 3]), elev(upper))
    assert np.allclose(elev(fb[:, -1, :3, 2]), elev(tool))


def test_standard_and_modified_tables_give_the_same_poses(irb6):
    modified = IRB6(convention="modified")
    q = random_q(irb6, np.random.default_rng(1), 500)
    assert np.abs(irb6.fkine(q) - modified.fkine(q)).max() < 1e-14
    assert np.abs(irb6.jacob0(q) - modified.jacob0(q)).max() < 1e-14
    assert np.allclose(modified.ikine(irb6.fkine(q), q0=q[0]), irb6.ikine(irb6.fkine(q), q0=q[0]))


def test_ik_of_fk_on_the_branch(irb6):
    q = random_q(irb6, np.random.default_rng(2), 2000)
    T = irb6.fkine(q)
    single = np.array([irb6.ikine(t) for t in T[:50]])
    assert np.abs(single - q[:50]).max() < 1e-10
    batch = np.array([irb6.ikine(t, q0=qq) for t, qq in zip(T, q)])
    assert np.abs(batch - q).max() < 1e-10


@given(st.integers(0, 10_000))
@settings(max_examples=30, deadline=None)
def test_fk_of_ik_is_the_pose(seed):
    irb6 = load("irb6")
    T = irb6.fkine(random_q(irb6, np.random.default_rng(seed), 64))
    assert np.abs(irb6.fkine(irb6.ikine(T)) - T).max() < 1e-12


def test_off_plane_orientation_is_rotated_into_the_arm_plane(irb6):
    q = abb_to_dh(np.radians([20, 10, 5, 30, 40]))
    T = irb6.fkine(q)
    tilt = np.eye(4)
    tilt[:3, :3] = (rotz(0.3) @ rotx(0.2))[:3, :3]
    T_off = T.copy()
    T_off[:3, :3] = tilt[:3, :3] @ T[:3, :3]
    q_proj = irb6.ikine(T_off, q0=q)
    T_proj = irb6.fkine(q_proj)
    assert np.allclose(T_proj[:3, 3], T[:3, 3], atol=1e-12)  # position kept exactly
    # the reached approach is the projection of the requested one into the arm plane
    p = T[:3, 3]
    M = np.array([-p[1], p[0], 0.0]) / np.hypot(p[0], p[1])
    Z = T_off[:3, 2]
    Zp = Z - (Z @ M) * M
    assert np.allclose(T_proj[:3, 2], Zp / np.linalg.norm(Zp), atol=1e-12)


def test_ik_is_continuous_along_a_path_through_180_degrees(irb6):
    a = np.radians(np.column_stack([np.linspace(150, 200, 300) * 0, np.full(300, 5.0),
                                    np.full(300, 5.0), np.full(300, 10.0),
                                    np.linspace(150, 230, 300)]))
    q = abb_to_dh(a)
    q_ik = irb6.ikine(irb6.fkine(q), q0=q[0])
    assert np.abs(np.diff(q_ik, axis=0)).max() < 0.01
    assert np.allclose(q_ik, q, atol=1e-10)


def test_thesis_targets_solve_inside_the_limits(irb6):
    for x, y, z, t4, t5 in THESIS_TARGETS:
        T = irb6.target_to_pose(np.array([x, y, z]) / 1000, np.radians(t4), np.radians(t5))
        q = irb6.ikine(T)
        a = dh_to_abb(q)
        assert np.all(a >= irb6.qlim[0]) and np.all(a <= irb6.qlim[1]), np.degrees(a)
        assert np.allclose(irb6.fkine(q), T, atol=1e-12)
        p, r4, r5 = pose_to_target(T, robot=irb6)
        assert np.allclose(p * 1000, [x, y, z]) and np.isclose(np.degrees(r4), t4)
        assert np.isclose(np.degrees(r5), t5)


def test_target_is_the_flange_centre_by_default():
    r = load("irb6")
    q = r.home()
    frames = r.fkine_all(q)
    wrist = frames[:, :3, 3][4]
    assert np.allclose(r.fkine(q)[:3, 3] - wrist, [0.095, 0.0, 0.0])
    tool = load("irb6", tcp=0.12)
    assert np.allclose(tool.fkine(q)[:3, 3] - wrist, [0.215, 0.0, 0.0])
    T = target_to_pose(np.array([0.8, 0.1, 1.0]), 0.1, 0.2)
    assert np.allclose(T[:3, 3], [0.8, 0.1, 1.0])


def test_out_of_reach_says_how_far(irb6):
    T = irb6.target_to_pose(np.array([2.0, 0.0, 0.7]), 0.0, 0.0)
    with pytest.raises(UnreachableError, match=r"out of reach: the wrist centre is 1905.0 mm"):
        irb6.ikine(T)
    Tb = irb6.fkine(random_q(irb6, np.random.default_rng(3), 10))
    Tb[7] = T
    with pytest.raises(UnreachableError, match="pose 7 of 10"):
        irb6.ikine(Tb)


def test_bad_irb6_input(irb6):
    with pytest.raises(InputError):
        abb_to_dh(np.zeros(4))
    with pytest.raises(InputError):
        irb6.target_to_pose([1.0, 2.0], 0.0, 0.0)
    with pytest.raises(InputError):
        irb6.target_to_pose([np.nan, 0.0, 1.0], 0.0, 0.0)


def test_singularity_margins(irb6):
    q = abb_to_dh(np.radians([0, 0, 0, 0, 0]))
    m = irb6.singularity_margins(q)
    assert np.isclose(m["shoulder axis"], 0.67) and np.isclose(m["elbow"], np.pi / 2)
    stretched = abb_to_dh(np.radians([0, 0, -90, 0, 0]))
    assert irb6.singularity_margins(stretched)["elbow"] < 1e-12


def test_dh_bounds_cover_the_abb_box(irb6):
    lo, hi = irb6.dh_bounds()
    q = random_q(irb6, np.random.default_rng(4), 1000)
    assert np.all(q >= lo - 1e-12) and np.all(q <= hi + 1e-12)


def test_limit_rates_are_abb_rates(irb6):
    """Speed limits apply to ABB axis rates: the rate map is the derivative of dh_to_abb."""
    rng = np.random.default_rng(5)
    q = random_q(irb6, rng, 20)
    qd = rng.normal(size=q.shape)
    h = 1e-6
    fd = (dh_to_abb(q + h * qd) - dh_to_abb(q - h * qd)) / (2 * h)
    assert np.allclose(irb6.limit_rates(qd), fd, atol=1e-8)
    puma = load("puma560")
    assert np.array_equal(puma.limit_rates(qd[:, :5].repeat(2, axis=1)[:, :6]),
                          qd[:, :5].repeat(2, axis=1)[:, :6])


def test_unreachable_error_names_the_pose_index(irb6):
    Tb = irb6.fkine(random_q(irb6, np.random.default_rng(6), 6))
    Tb[4, :3, 3] = [3.0, 0.0, 0.7]
    with pytest.raises(UnreachableError) as info:
        irb6.ikine(Tb)
    assert info.value.index == 4
