"""Servo law, saturation, gains and the plant against independent references."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from robolang.control import Plant, ServoLoop, plant_robot, tune_gains
from robolang.control.plant import COULOMB_EPS, DEFAULT_PAYLOAD
from robolang.errors import InputError
from tests.robot.reference_ne import inertia_reference, rne_reference


def test_gains_follow_the_formula(robot):
    """Kp = m·ω², Kd = 2ζ·m·ω, Kff = G²·B (docs/control.md), with m the largest diagonal
    of M(q) over the samples, computed by the independent Newton–Euler of tests/robot."""
    rng = np.random.default_rng(7)
    samples = robot.home() + rng.uniform(-0.5, 0.5, (4, 5))
    g = tune_gains(robot, bandwidth_hz=10.0, damping=0.8, samples=samples)
    m = np.max([np.diag(inertia_reference(robot, q, armature=True)) for q in samples], axis=0)
    w = 2 * np.pi * 10.0
    np.testing.assert_allclose(g.inertia, m, rtol=1e-9)
    np.testing.assert_allclose(g.Kp, m * w * w, rtol=1e-9)
    np.testing.assert_allclose(g.Kd, 2 * 0.8 * m * w, rtol=1e-9)
    np.testing.assert_allclose(g.Kff, np.asarray(robot.G) ** 2 * np.asarray(robot.B), rtol=1e-12)
    # by default the inertia is the largest diagonal over the workspace, never below home's
    g = tune_gains(robot, bandwidth_hz=10.0, damping=0.8)
    assert np.all(g.inertia >= np.diag(inertia_reference(robot, robot.home(), armature=True))
                  * (1 - 1e-9))
    with pytest.raises(InputError):
        tune_gains(robot, bandwidth_hz=100.0)          # 2π·100·0.001 > 0.15


def test_torque_saturates_at_the_motor_limit(robot):
    plant = Plant(robot, dt=0.001)
    loop = ServoLoop(plant, tune_gains(robot), robot.tau_max)
    x = np.concatenate([robot.home(), np.zeros(5)])
    m = 200
    q_ref = np.tile(robot.home() + np.radians([5.0, 5.0, -5.0, 10.0, 10.0]), (m, 1))
    run = loop.run(x, q_ref, np.zeros((m, 5)), np.zeros((m, 5)))
    assert np.all(np.abs(run.tau) <= robot.tau_max + 1e-9)
    assert np.all(run.saturated[0])                          # a 5° step saturates every joint
    assert np.allclose(np.abs(run.tau[run.saturated]),
                       np.broadcast_to(robot.tau_max, run.tau.shape)[run.saturated])
    # and the loop still converges towards the step
    assert np.all(np.abs(run.q[-1] - q_ref[-1]) < np.abs(run.q[0] - q_ref[0]))


def test_servo_law_unsaturated(robot):
    """One sample: u = Kp·e + Kd·ė + Kff·v + τff exactly (before the plant moves)."""
    g = tune_gains(robot)
    loop = ServoLoop(Plant(robot), g, np.full(5, 1e9))
    x = np.concatenate([robot.home(), np.full(5, 0.01)])
    q_ref = (robot.home() + 1e-4)[None]
    v = np.full((1, 5), 0.02)
    ff = np.full((1, 5), 3.0)
    u = loop.run(x.copy(), q_ref, v, ff).tau[0]
    expect = g.Kp * 1e-4 + g.Kd * (0.02 - 0.01) + g.Kff * 0.02 + 3.0
    assert np.allclose(u, expect, rtol=1e-12, atol=1e-9)


@settings(max_examples=20, deadline=None)
@given(st.lists(st.floats(-0.5, 0.5), min_size=5, max_size=5),
       st.lists(st.floats(0.3, 1.0), min_size=5, max_size=5),
       st.lists(st.booleans(), min_size=5, max_size=5),
       st.lists(st.floats(-100, 100), min_size=5, max_size=5))
def test_plant_accel_matches_robot_forward_dynamics(robot, dq, speed, sign, tau):
    """Away from rest (|q̇| ≫ ε, tanh = ±1) the plant solves M(q)·q̈ = τ − h(q, q̇) with
    armature and friction, M and h from the independent Newton–Euler of tests/robot."""
    qd = np.where(sign, 1.0, -1.0) * np.array(speed)
    assert np.all(np.abs(qd) / COULOMB_EPS > 20)
    q = robot.home() + np.array(dq)
    p = Plant(robot)
    ref = reference_accel(robot, q, qd, np.array(tau))
    assert np.allclose(p.accel(q, qd, np.array(tau)), ref, rtol=1e-8, atol=1e-8)


def reference_accel(robot, q, qd, tau):
    """``q̈ = M(q)⁻¹·(τ − h(q, q̇))`` from the reference Newton–Euler (sign-function friction)."""
    M = inertia_reference(robot, q, armature=True)
    h = rne_reference(robot, q, qd, np.zeros_like(q), armature=True, friction=True)
    return np.linalg.solve(M, tau - h)


def test_plant_integration_agrees_with_a_reference_rk4(robot):
    """50 ms of motion under a constant torque, every joint moving (so the Coulomb friction
    keeps its sign): the plant (8 semi-implicit Euler substeps) against a classical RK4 of the
    reference dynamics at 0.1 ms. Both hold the torque and the friction over each 1 ms servo
    period (docs/control.md). Semi-implicit Euler is first order: 0.125 ms steps over 50 ms
    leave an error under 1e-4 rad and 2e-3 rad/s, while the joints move more than 1e-2 rad
    and their speeds change by more than 0.5 rad/s."""
    q0 = robot.home() + np.array([0.1, 0.2, -0.3, 0.2, 0.1])
    qd0 = np.array([0.5, -0.5, 0.5, -1.0, 1.0])
    tau = np.array([20.0, -40.0, 30.0, 2.0, -1.0])
    plant = Plant(robot, dt=0.001, substeps=8)
    x = np.concatenate([q0, qd0])
    for _ in range(50):
        plant.step(x, tau)

    zero = np.zeros(5)

    def f(y, friction):
        q, qd = y[:5], y[5:]
        h = rne_reference(robot, q, qd, zero, armature=True)       # C(q, q̇)·q̇ + g(q)
        qdd = np.linalg.solve(inertia_reference(robot, q, armature=True), tau - friction - h)
        return np.concatenate([qd, qdd])

    y, h = np.concatenate([q0, qd0]), 1e-4
    for _ in range(50):                                  # servo periods
        q, qd = y[:5], y[5:]
        friction = (rne_reference(robot, q, qd, zero, armature=True, friction=True)
                    - rne_reference(robot, q, qd, zero, armature=True))
        for _ in range(10):
            k1 = f(y, friction)
            k2 = f(y + h / 2 * k1, friction)
            k3 = f(y + h / 2 * k2, friction)
            k4 = f(y + h * k3, friction)
            y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert np.all(np.sign(y[5:]) == np.sign(qd0))        # friction kept its sign
    assert np.max(np.abs(y[:5] - q0)) > 1e-2             # it moved …
    assert np.max(np.abs(y[5:] - qd0)) > 0.5             # … and accelerated
    np.testing.assert_allclose(x[:5], y[:5], rtol=0, atol=1e-4)
    np.testing.assert_allclose(x[5:], y[5:], rtol=0, atol=2e-3)


def test_payload_plant_adds_the_point_mass_gravity(robot):
    """τ_plant − τ_model = J_v(q)ᵀ·m·(0, 0, 9.81) for a point mass at the TCP (independent)."""
    plant = plant_robot(robot, "payload")
    for q in (robot.home(), robot.home() + np.array([0.3, -0.2, 0.4, 0.5, 1.0])):
        J = robot.jacob0(q)[:3]
        extra = J.T @ (DEFAULT_PAYLOAD * np.array([0.0, 0.0, 9.81]))
        assert np.allclose(plant.gravload(q) - robot.gravload(q), extra, atol=1e-9)
    assert plant.fingerprint() != robot.fingerprint()


def test_masses_plant_scales_gravity_by_ten_percent(robot):
    plant = plant_robot(robot, "masses")
    q = robot.home() + np.array([0.3, -0.2, 0.4, 0.5, 1.0])
    assert np.allclose(plant.gravload(q), 1.1 * robot.gravload(q), atol=1e-9)
    assert plant_robot(robot, "exact") is robot
    with pytest.raises(InputError):
        plant_robot(robot, "heavy")


def test_plant_integration_is_deterministic_and_converges(robot):
    """Free motion under gravity: bit-identical twice; 2 vs 8 substeps agree closely."""
    def fall(sub):
        p = Plant(robot, substeps=sub)
        x = np.concatenate([robot.home() + np.array([0, 0.2, -0.3, 0.1, 0]), np.zeros(5)])
        for _ in range(300):
            p.step(x, np.zeros(5))
        return x
    assert np.array_equal(fall(2), fall(2))
    assert np.max(np.abs(fall(2)[:5] - fall(8)[:5])) < 2e-3


@settings(max_examples=20, deadline=None)
@given(st.lists(st.floats(-0.6, 0.6), min_size=15, max_size=15),
       st.lists(st.floats(0.05, 3.0), min_size=2, max_size=2))
def test_trapezoid_path_stops_at_every_point_within_limits(robot, v, times):
    from robolang.control import trapezoid_path
    pts = robot.home() + np.array(v).reshape(3, 5)
    traj, notes = trapezoid_path(robot, pts, np.array(times), dt=0.001)
    assert traj.duration >= sum(times) - 1e-9
    for p in pts:                                  # passes each point exactly, at rest
        i = int(np.argmin(np.max(np.abs(traj.q - p), axis=1)))
        assert np.max(np.abs(traj.q[i] - p)) < 1e-12 and np.max(np.abs(traj.qd[i])) < 1e-12
    assert np.all(np.abs(traj.qd) <= robot.qd_max) and np.all(np.abs(traj.qdd) <= robot.qdd_max)
    abb_qd, abb_qdd = robot.limit_rates(traj.qd), robot.limit_rates(traj.qdd)   # motor axes
    assert np.all(np.abs(abb_qd) <= robot.qd_max) and np.all(np.abs(abb_qdd) <= robot.qdd_max)
    assert np.all(np.diff(traj.t) > 0)
