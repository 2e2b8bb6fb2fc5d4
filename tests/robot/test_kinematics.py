"""Forward kinematics, Jacobian, numerical IK, shapes and errors."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robolang.errors import InputError, ModelError, RobolangError, UnreachableError
from robolang.robot import Robot, from_arrays, load
from robolang.robot.dh import dh_modified, dh_standard, rotation_log, rotx, rotz, transl
from tests.robot.helpers import random_q

angles = st.floats(-np.pi, np.pi, allow_nan=False)


@given(angles, st.floats(-2, 2), st.floats(-2, 2), angles)
@settings(max_examples=50, deadline=None)
def test_dh_closed_forms_are_the_products(theta, d, a, alpha):
    assert np.allclose(dh_standard(theta, d, a, alpha),
                       rotz(theta) @ transl(z=d) @ transl(x=a) @ rotx(alpha), atol=1e-14)
    assert np.allclose(dh_modified(theta, d, a, alpha),
                       rotx(alpha) @ transl(x=a) @ rotz(theta) @ transl(z=d), atol=1e-14)


@pytest.mark.parametrize("name", ["irb6", "puma560", "stanford"])
def test_shapes_single_and_batch(robots, name):
    r = robots[name]
    q = random_q(r, np.random.default_rng(0), 7)
    assert r.fkine(q[0]).shape == (4, 4) and r.fkine(q).shape == (7, 4, 4)
    assert r.jacob0(q[0]).shape == (6, r.n) and r.jacob0(q).shape == (7, 6, r.n)
    assert r.rne(q[0], q[0], q[0]).shape == (r.n,) and r.rne(q, q, q).shape == (7, r.n)
    assert r.inertia(q[0]).shape == (r.n, r.n)
    assert np.ndim(r.manipulability(q[0])) == 0 and r.manipulability(q).shape == (7,)
    assert np.allclose(r.fkine(q)[3], r.fkine(q[3]))


@pytest.mark.parametrize("name", ["irb6", "puma560", "stanford"])
def test_jacobian_matches_finite_differences(robots, name):
    r = robots[name]
    q = random_q(r, np.random.default_rng(1), 1)[0]
    J = r.jacob0(q)
    h = 1e-6
    T0 = r.fkine(q)
    for j in range(r.n):
        dq = np.zeros(r.n)
        dq[j] = h
        Tp, Tm = r.fkine(q + dq), r.fkine(q - dq)
        v = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
        w = rotation_log(Tp[:3, :3] @ Tm[:3, :3].T) / (2 * h)
        assert np.allclose(J[:3, j], v, atol=1e-7)
        assert np.allclose(J[3:, j], w, atol=1e-7)
    assert T0.shape == (4, 4)


@pytest.mark.parametrize("name", ["puma560", "stanford"])
def test_numerical_ik_path_is_continuous_and_exact(robots, name):
    r = robots[name]
    rng = np.random.default_rng(2)
    q0 = random_q(r, rng, 1)[0] * 0.5
    if name == "stanford":
        q0[2] = 0.6
    q1 = q0 + rng.uniform(-0.4, 0.4, r.n) * np.where(r.sigma, 0.2, 1.0)
    s = np.linspace(0, 1, 400)[:, None]
    path = q0 + s * (q1 - q0)
    T = r.fkine(path)
    q = r.ikine(T, q0=q0)
    assert np.abs(r.fkine(q) - T).max() < 1e-9
    assert np.abs(np.diff(q, axis=0)).max() < 0.05  # no jumps along the path
    assert np.allclose(q, path, atol=1e-6)  # same branch as the path it came from


def test_numerical_ik_out_of_reach(robots):
    r = robots["puma560"]
    T = r.fkine(np.zeros(6))
    T[:3, 3] = [3.0, 0.0, 0.0]
    with pytest.raises(UnreachableError, match="out of reach"):
        r.ikine(T)


@pytest.mark.parametrize("bad", [np.zeros(5), np.zeros((3, 7)), [[np.nan] * 6], "abc"])
def test_bad_joint_input_is_an_input_error(robots, bad):
    with pytest.raises(InputError):
        robots["puma560"].fkine(bad)


def test_bad_pose_input(robots):
    with pytest.raises(InputError, match="homogeneous"):
        robots["puma560"].ikine(np.ones((4, 4)))
    with pytest.raises(InputError, match="shape"):
        robots["irb6"].ikine(np.eye(3))
    assert issubclass(InputError, ValueError) and issubclass(InputError, RobolangError)


def test_unknown_model_and_bad_tables():
    with pytest.raises(ModelError, match="unknown robot"):
        load("kuka")
    with pytest.raises(ModelError):
        Robot(np.zeros((3, 3)))
    with pytest.raises(ModelError):
        Robot.from_dyn(np.zeros((3, 19)))


@pytest.mark.parametrize("name", ["irb6", "puma560", "stanford"])
def test_dyn_matrix_and_arrays_round_trip(robots, name):
    r = robots[name]
    assert r.dyn.shape == (r.n, 20)
    r2 = from_arrays(*r.to_arrays())
    assert type(r2) is type(r) and r2.fingerprint() == r.fingerprint()
    q = random_q(r, np.random.default_rng(3), 5)
    assert np.array_equal(r2.rne(q, q, q, armature=True, friction=True),
                          r.rne(q, q, q, armature=True, friction=True))
    r3 = Robot.from_dyn(r.dyn)
    assert np.array_equal(r3.dyn, r.dyn)


def test_fingerprint_differs_with_the_robot(robots):
    from robolang.robot.irb6 import IRB6
    assert IRB6(tcp=0.1).fingerprint() != robots["irb6"].fingerprint()
    assert robots["puma560"].fingerprint() != robots["stanford"].fingerprint()


def test_numerical_ik_near_the_stretched_arm(robots):
    """A reachable pose 0.001 rad from the Puma's stretched singularity, inside its joint
    limits, still solves (restarts from other guesses before a pose is called unreachable)."""
    r = robots["puma560"]
    q = np.array([0.0, np.pi / 2 + 0.001, -np.pi / 2 - 0.001, 0.0, 0.3, 0.0])
    assert np.all((q >= r.qlim[0]) & (q <= r.qlim[1]))
    T = r.fkine(q)
    assert np.abs(r.fkine(r.ikine(T)) - T).max() < 1e-9


def test_numerical_ik_respects_the_joint_limits(robots):
    """Every solution of this pose has the elbow at +90° or more (Newton from 2000 random
    starts without limits; the Puma's elbow stops at +45°): refused as a limit."""
    r = robots["puma560"]
    T = r.fkine(np.array([0.0, -np.pi / 2 + 0.001, np.pi / 2 - 0.001, 0.0, 0.3, 0.0]))
    with pytest.raises(UnreachableError, match="within its joint limits") as info:
        r.ikine(T)
    assert info.value.reason == "limit" and info.value.joint in r.names
