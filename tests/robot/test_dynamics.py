"""Dynamics on Pinocchio against an independent numpy Newton–Euler and the Robotics Toolbox."""

import numpy as np
import pytest

from tests.robot.helpers import random_q
from tests.robot.reference_ne import inertia_reference, rne_reference

MODELS = ("irb6", "puma560", "stanford")
RTOL = 1e-9


def close(a, b, rtol=RTOL):
    """Relative agreement, scaled by the magnitude of the reference (at least 1)."""
    a, b = np.asarray(a), np.asarray(b)
    scale = max(1.0, float(np.abs(b).max()))
    return np.abs(a - b).max() <= rtol * scale


@pytest.fixture(params=MODELS)
def robot(request, robots):
    return robots[request.param]


def _samples(robot, seed=0, N=12):
    rng = np.random.default_rng(seed)
    q = random_q(robot, rng, N)
    return q, rng.normal(size=q.shape), rng.normal(size=q.shape)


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


# --------------------------------------------------------------------- the Toolbox as a peer
rtb = pytest.importorskip("roboticstoolbox", reason="roboticstoolbox-python (extra 'bench') is not installed")


@pytest.fixture(params=["puma560", "stanford"])
def pair(request, robots):
    peer = {"puma560": rtb.models.DH.Puma560, "stanford": rtb.models.DH.Stanford}[request.param]()
    return robots[request.param], peer


def test_toolbox_kinematics(pair):
    robot, peer = pair
    q, _, _ = _samples(robot, seed=5)
    for qq, T, J in zip(q, robot.fkine(q), robot.jacob0(q)):
        assert close(T, peer.fkine(qq).A)
        assert close(J, peer.jacob0(qq))


def test_toolbox_dynamics(pair):
    robot, peer = pair
    q, qd, qdd = _samples(robot, seed=6)
    for qq, v, a in zip(q, qd, qdd):
        assert close(robot.gravload(qq), peer.gravload(qq))
        assert close(robot.inertia(qq, armature=True), peer.inertia(qq))
        assert close(robot.rne(qq, v, a, armature=True, friction=True), peer.rne(qq, v, a))
        nofric = peer.nofriction(coulomb=True, viscous=True)
        assert close(robot.rne(qq, v, a, armature=True), nofric.rne(qq, v, a))
