"""Dynamics on Pinocchio against an independent numpy Newton–Euler and the Robotics Toolbox."""

import numpy as np
import pytest

from tests.robot.helpers import close, random_q, samples as _samples
from tests.robot.reference_ne import inertia_reference, rne_reference

MODELS = ("irb6", "puma560", "stanford")


@pytest.fixture(params=MODELS)
def robot(request, robots):
    return robots[request.param]


@pytest.mark.parametrize("armature,friction", [(False, False), (True, False), (False, True), (True, True)])
def test_rne_matches_reference(robot, armature, friction):
    q, qd, qdd = _samples(robot)
    tau = robot.rne(q, qd, qdd, armature=armature, friction=friction)
    ref = np.array([rne_reference(robot, *s, armature=armature, friction=friction)
                    for s in zip(q, qd, qdd)])
    assert tau.shape == q.shape
    assert close(tau, ref)


def test_single_sample_equals_batch(robot):
    q, qd, qdd = _samples(robot, seed=1, N=2500)  # long enough to run on two threads
    batch = robot.rne(q, qd, qdd, armature=True, friction=True)
    for k in (0, 1234, 2499):
        assert np.allclose(robot.rne(q[k], qd[k], qdd[k], armature=True, friction=True),
                           batch[k], rtol=0, atol=1e-12)


def test_gravload_and_gravity_vector(robot):
    q, _, _ = _samples(robot, seed=2)
    z = np.zeros_like(q)
    g = robot.gravload(q)
    assert close(g, np.array([rne_reference(robot, qq, zz, zz) for qq, zz in zip(q, z)]))
    g2 = robot.gravload(q, gravity=(0.0, 0.0, -2 * 9.81))
    assert close(g2, 2 * g)


def test_inertia_symmetric_positive_definite(robot):
    q, _, _ = _samples(robot, seed=3)
    M = robot.inertia(q)
    assert M.shape == (len(q), robot.n, robot.n)
    assert np.allclose(M, np.swapaxes(M, 1, 2), atol=0)
    assert np.all(np.linalg.eigvalsh(M + np.eye(robot.n) * 0) > -1e-12)
    Ma = robot.inertia(q, armature=True)
    assert np.all(np.linalg.eigvalsh(Ma) > 0)
    for k in range(3):
        assert close(M[k], inertia_reference(robot, q[k]))
        assert close(Ma[k], inertia_reference(robot, q[k], armature=True))


def test_accel_inverts_rne(robot):
    q, qd, qdd = _samples(robot, seed=4, N=50)
    for flags in ({}, {"armature": True, "friction": True}):
        tau = robot.rne(q, qd, qdd, **flags)
        assert np.allclose(robot.accel(q, qd, tau, **flags), qdd, rtol=1e-7, atol=1e-7)
    assert np.allclose(robot.accel(q[0], qd[0], robot.rne(q[0], qd[0], qdd[0])), qdd[0], atol=1e-7)


def test_coulomb_friction_ignores_rounding_noise(robots):
    """A joint at standstill up to rounding (|q̇| ~ 1e-14) gets no Coulomb torque."""
    r = robots["puma560"]
    noise = np.array([4e-14, -4e-14, 0.0, 1e-12, -1e-12, 0.0])
    assert np.allclose(r.friction(noise), r.G ** 2 * r.B * noise, atol=1e-20)
    real = np.array([1e-3, -1e-3, 0.0, 0.0, 0.0, 0.0])
    f = r.friction(real)
    assert np.isclose(f[0], r.G[0] ** 2 * r.B[0] * 1e-3 + abs(r.G[0]) * r.Tc[0, 0])
    assert np.isclose(f[1], -r.G[1] ** 2 * r.B[1] * 1e-3 + abs(r.G[1]) * r.Tc[1, 1])


@pytest.mark.parametrize("N", [500, 3000])        # Pinocchio's RNEA, the generated one
@pytest.mark.parametrize("name", ["irb6", "puma560"])
def test_drive_terms_are_the_documented_sums_bit_for_bit(robots, name, N):
    """``rne(armature, friction)`` is the rigid-body torque plus ``G²·Jm·q̈`` plus
    ``friction(q̇)``, added in that order (docs/control.md): the same floats exactly,
    standstill, the standstill band's edges and both signs included."""
    r = robots[name]
    rng = np.random.default_rng(11)
    q = rng.uniform(-2, 2, (N, r.n))
    qd = rng.uniform(-1, 1, (N, r.n))
    qd[::5] = 0.0
    qd[1::7] = 2e-9
    qd[2::9] = -2e-9
    qd[3::11] = 5e-10
    qdd = rng.uniform(-3, 3, (N, r.n))
    expected = r.rne(q, qd, qdd)
    expected = expected + r.G ** 2 * r.Jm * qdd
    expected = expected + r.friction(qd)
    got = r.rne(q, qd, qdd, armature=True, friction=True)
    assert np.array_equal(got, expected)
