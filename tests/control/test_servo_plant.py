"""Servo law, saturation, gains and the plant against independent references."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from robolang.control import Plant, ServoLoop, plant_robot, tune_gains
from robolang.control.plant import COULOMB_EPS, DEFAULT_PAYLOAD
from robolang.errors import InputError


def test_gains_follow_the_formula(robot):
    g = tune_gains(robot, bandwidth_hz=10.0, damping=0.8)
    w = 2 * np.pi * 10.0
    assert np.allclose(g.Kp, g.inertia * w * w) and np.allclose(g.Kd, 2 * 0.8 * g.inertia * w)
    assert np.allclose(g.Kff, robot.G ** 2 * robot.B)
    # the inertia used is the largest diagonal over the workspace, never below home's
    assert np.all(g.inertia >= np.diag(robot.inertia(robot.home(), armature=True)) - 1e-12)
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
    """Away from rest (|q̇| ≫ ε, tanh = ±1) the plant is robot.accel with armature and friction."""
    qd = np.where(sign, 1.0, -1.0) * np.array(speed)
    assert np.all(np.abs(qd) / COULOMB_EPS > 20)
    q = robot.home() + np.array(dq)
    p = Plant(robot)
    ref = robot.accel(q, qd, np.array(tau), armature=True, friction=True)
    assert np.allclose(p.accel(q, qd, np.array(tau)), ref, rtol=1e-9, atol=1e-9)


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
