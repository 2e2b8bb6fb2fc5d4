"""The configuration-free torque bound (``Robot.torque_bound``, docs/motion.md "Shortest
feasible time") against Pinocchio's inverse dynamics (``rne``) at random and extreme
states: the bound must hold at every configuration and every speed and acceleration within
the given magnitudes."""

import numpy as np
from hypothesis import given, settings, strategies as st

from robolang.robot import load

ROBOTS = {name: load(name) for name in ("irb6", "puma560")}


@settings(max_examples=60, deadline=None)
@given(name=st.sampled_from(sorted(ROBOTS)), seed=st.integers(0, 2 ** 32 - 1),
       vmax=st.floats(0.0, 4.0), amax=st.floats(0.0, 20.0))
def test_bound_holds_at_random_states_within_the_peaks(name, seed, vmax, amax):
    robot = ROBOTS[name]
    rng = np.random.default_rng(seed)
    qd_abs = rng.uniform(0.0, vmax, robot.n)
    qdd_abs = rng.uniform(0.0, amax, robot.n)
    bound = robot.torque_bound(qd_abs, qdd_abs)
    N = 2000
    q = rng.uniform(-np.pi, np.pi, (N, robot.n))
    # interior states and the box's corners (where the quadratic terms peak)
    qd = rng.uniform(-1.0, 1.0, (N, robot.n)) * qd_abs
    qdd = rng.uniform(-1.0, 1.0, (N, robot.n)) * qdd_abs
    qd[N // 2:] = np.sign(qd[N // 2:]) * qd_abs
    qdd[N // 2:] = np.sign(qdd[N // 2:]) * qdd_abs
    tau = np.abs(robot.rne(q, qd, qdd, armature=True, friction=True))
    assert np.all(tau <= bound * (1 + 1e-12)), (tau.max(axis=0), bound)


def test_base_joint_with_a_vertical_axis_carries_no_gravity():
    # IRB-6 waist: vertical axis, so gravity has no moment about it; at rest the bound is
    # the Coulomb term alone, |G|·max|Tc±| = 120 · 0.1 N·m (docs/irb6.md drive data)
    robot = ROBOTS["irb6"]
    assert robot.torque_bound(np.zeros(5), np.zeros(5))[0] == 120 * 0.1


def test_waist_turn_bound_is_the_inertia_bound_times_the_acceleration():
    # only the waist moves: no centripetal moment about a fixed axis, so the bound grows
    # with the acceleration alone (for a speed it adds only the viscous term G²·B·|q̇|)
    robot = ROBOTS["irb6"]
    z = np.zeros(5)
    b0 = robot.torque_bound(z, z)[0]
    b1 = robot.torque_bound(np.array([2.0, 0, 0, 0, 0]), z)[0]
    assert b1 - b0 == np.float64(120.0 ** 2 * robot.B[0] * 2.0)


def test_prismatic_joint_gives_no_bound():
    robot = load("stanford")
    assert np.all(np.isinf(robot.torque_bound(np.ones(robot.n), np.ones(robot.n))))


def test_bound_holds_for_urdf_robots():
    # the URDF robots' reduced Pinocchio models (revolute joints of any axis, placements
    # with rotations): the same inequality at the box's corners
    from importlib import metadata

    import pytest
    try:
        metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        pytest.skip("pip install -e '.[robots]'")
    for name in ("ur5", "panda"):
        robot = load(name)
        rng = np.random.default_rng(5)
        for _ in range(10):
            qd_abs = rng.uniform(0.0, 3.0, robot.n)
            qdd_abs = rng.uniform(0.0, 15.0, robot.n)
            bound = robot.torque_bound(qd_abs, qdd_abs)
            q = rng.uniform(-np.pi, np.pi, (1000, robot.n))
            qd = np.sign(rng.uniform(-1, 1, (1000, robot.n))) * qd_abs
            qdd = np.sign(rng.uniform(-1, 1, (1000, robot.n))) * qdd_abs
            tau = np.abs(robot.rne(q, qd, qdd, armature=True, friction=True))
            assert np.all(tau <= bound), (name, tau.max(axis=0), bound)
