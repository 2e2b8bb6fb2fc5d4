"""The IRB-6's closed-form IK on per-entry rows against its previous implementation
(tests/robot/reference_irb6_ik.py), fkine and the Robotics Toolbox's forward kinematics
(docs/performance.md, "Trajectory engine")."""

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from robolang.errors import InputError, UnreachableError
from robolang.robot._arrays import batch_pose_rows
from robolang.robot.irb6 import IRB6
from tests.robot.reference_irb6_ik import ikine_reference

angles = arrays(np.float64, (6, 5), elements=st.floats(-3.0, 3.0, allow_nan=False))
tools = st.tuples(st.floats(0.0, 0.3), st.floats(-3.0, 3.0))


def _elbow_bent(q):
    """``q`` with the elbow at least 0.02 rad from stretched or folded (``|sin q3| ≳ 0.02``),
    on the IK's own branch (``q3 ∈ (−π, 0)``)."""
    q = q.copy()
    q[:, 2] = -(0.02 + np.abs(q[:, 2]) % (np.pi - 0.04))
    return q


def _off_pi(steps):
    """No step within 1e-9 of ±π (mod 2π), where unwrapping decides by the last bit."""
    return bool(np.all(np.abs(np.abs((steps + np.pi) % (2 * np.pi) - np.pi) - np.pi) > 1e-9))


@given(q=angles, tool=tools, shift=st.integers(-1, 1))
@settings(max_examples=300, deadline=None)
def test_equals_the_previous_implementation(q, tool, shift):
    """Same joints as before to 1e-12 on poses the arm takes, away from the elbow's
    stretched/folded singularity, where ``q3 = −acos D`` turns a rounding of D into
    ``δD/sin q3`` (both implementations are equally accurate there: see the round trip)."""
    q = _elbow_bent(q)
    robot = IRB6(tcp=tool[0], tool_roll=tool[1])
    T = robot.fkine(q)
    q0 = q[0] + 2.0 * np.pi * shift              # a start a turn away: unwrap to it
    ref = ikine_reference(robot, T, q0)
    assume(_off_pi(np.diff(np.vstack([q0, ref]), axis=0)))
    got = robot.ikine(T, q0=q0)
    assert np.abs(got - ref).max() <= 1e-12
    one = ikine_reference(robot, T[3], q0)
    assume(_off_pi(one - q0))
    assert np.abs(robot.ikine(T[3], q0=q0) - one).max() <= 1e-12


@given(q=angles, tool=tools)
@settings(max_examples=200, deadline=None)
def test_round_trip_through_fkine(q, tool):
    robot = IRB6(tcp=tool[0], tool_roll=tool[1])
    T = robot.fkine(_elbow_bent(q))
    assert np.abs(robot.fkine(robot.ikine(T, q0=q[0])) - T).max() <= 1e-12


def test_round_trip_through_the_robotics_toolbox():
    """A second implementation of the forward kinematics: the Toolbox's DHRobot built from
    the IRB-6's table and tool puts the solved joints on the poses."""
    rtb = pytest.importorskip("roboticstoolbox",
                              reason="roboticstoolbox-python (extra 'bench') is not installed")
    from spatialmath import SE3
    robot = IRB6(tcp=0.1, tool_roll=0.3)
    peer = rtb.DHRobot([rtb.RevoluteDH(alpha=r[0], a=r[1], d=r[3], offset=r[2])
                        for r in robot.dyn], tool=SE3(robot.tool, check=False))
    rng = np.random.default_rng(4)
    q = rng.uniform(-1.2, 1.2, (200, 5))
    T = peer.fkine(q).A
    sol = robot.ikine(np.asarray(T), q0=q[0])
    assert np.abs(np.asarray(peer.fkine(sol).A) - np.asarray(T)).max() <= 1e-12


def test_refusals_name_the_pose():
    robot = IRB6()
    T = robot.fkine(np.zeros((4, 5)))
    far = T.copy()
    far[2, :3, 3] = [5.0, 0.0, 1.0]
    with pytest.raises(UnreachableError, match="pose 2 of 4 is out of reach") as e:
        robot.ikine(far)
    assert e.value.index == 2
    side = T.copy()
    side[1, :3, :3] = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])   # approach along −y
    side[1, :3, 3] = [1.0, 0.0, 0.9]                                    # arm plane y = 0
    with pytest.raises(UnreachableError, match="pose 1 of 4 has its tool axis perpendicular"):
        robot.ikine(side)


@pytest.mark.parametrize("bad, index", [
    (lambda T: T.__setitem__((2, 3, 0), 1e-6), 2),          # last row
    (lambda T: T.__setitem__((1, 0, 0), 1.01), 1),          # not orthonormal
    (lambda T: T.__setitem__((3, slice(0, 3), 0), -T[3, :3, 0]), 3),   # det −1
])
def test_pose_rows_refuse_what_batch_poses_refused(bad, index):
    T = IRB6().fkine(np.random.default_rng(1).uniform(-1, 1, (4, 5)))
    bad(T)
    with pytest.raises(InputError, match=rf"T\[{index}\] is not a homogeneous transform"):
        batch_pose_rows(T)
    with pytest.raises(InputError, match="non-finite"):
        batch_pose_rows(np.full((2, 4, 4), np.nan))


def test_pose_rows_are_the_entries():
    T = IRB6().fkine(np.random.default_rng(2).uniform(-1, 1, (7, 5)))
    a, E, single = batch_pose_rows(T)
    assert not single and E.shape == (3, 4, 7) and E.flags.c_contiguous
    assert np.array_equal(E, T[:, :3, :].transpose(1, 2, 0))
