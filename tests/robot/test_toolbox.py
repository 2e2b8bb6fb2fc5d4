"""Robot layer against the Robotics Toolbox (skipped, with the reason, where it is not installed)."""

import numpy as np
import pytest

from tests.robot.helpers import close, samples as _samples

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


def test_irb6_against_a_toolbox_robot_built_from_its_matrix(robots):
    """The Toolbox, given the IRB-6's 20-column matrix and tool, computes the same figures."""
    from roboticstoolbox import DHRobot, RevoluteDH
    from spatialmath import SE3

    irb6 = robots["irb6"]
    peer = DHRobot([RevoluteDH(alpha=r[0], a=r[1], d=r[3], offset=r[2], m=r[5], r=r[6:9],
                               I=[r[9], r[10], r[11], r[12], r[13], r[14]], Jm=r[15], G=r[16],
                               B=r[17], Tc=[r[18], r[19]]) for r in irb6.dyn],
                   tool=SE3(irb6.tool, check=False), name="irb6")
    q, qd, qdd = _samples(irb6, seed=7)
    for qq, v, a in zip(q, qd, qdd):
        assert close(irb6.fkine(qq), peer.fkine(qq).A)
        assert close(irb6.jacob0(qq), peer.jacob0(qq))
        assert close(irb6.gravload(qq), peer.gravload(qq))
        assert close(irb6.inertia(qq, armature=True), peer.inertia(qq))
        assert close(irb6.rne(qq, v, a, armature=True, friction=True), peer.rne(qq, v, a))
        assert close(irb6.accel(qq, v, irb6.rne(qq, v, a, armature=True, friction=True),
                                armature=True, friction=True), a, rtol=1e-8)
