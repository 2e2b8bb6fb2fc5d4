"""Every kind of refusal, its attributes and its message."""

import math

import numpy as np
import pytest

from robolang.errors import InputError, MotionRefused
from robolang.motion import (JointRequest, Trajectory, check, compute, joint_via,
                             with_dynamics)
from robolang.robot import Robot, load
from robolang.robot.irb6 import abb_to_dh

from .conftest import PUMA_Q0


def abb(*deg):
    return abb_to_dh(np.radians(np.array(deg, dtype=float)))


def refusal(robot, traj, **kw):
    with pytest.raises(MotionRefused) as e:
        check(robot, traj, **kw)
    return e.value


def test_position_limit_in_abb_angles(irb6):
    tr = with_dynamics(irb6, joint_via([abb(0, 0, 0, 0, 0), abb(0, 0, 50, 0, 0)], [3.0]))
    e = refusal(irb6, tr)
    assert e.kind == "position" and e.joint == "elbow"
    assert e.limit == pytest.approx(math.radians(40.0)) and e.value > e.limit
    # positions are compared with a tolerance of 1e-9 rad (docs/motion.md "Checks")
    first = np.argmax(irb6.limit_coords(tr.q)[:, 2] > math.radians(40.0) + 1e-9)
    assert e.time == tr.t[first]
    assert e.value == pytest.approx(math.radians(50.0))           # the peak: 10° too far
    assert ("joint 'elbow' position exceeds the limit 40.00 deg at t = "
            f"{e.time:.3f} s, by up to 10.00 deg (peak 50.00 deg)") == str(e)
    assert e.min_time is None


def test_prismatic_position_in_mm():
    st = load("stanford")
    q0 = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    tr = joint_via([q0, q0 + [0, 0, 0.5, 0, 0, 0]], [3.0])
    e = refusal(st, tr)
    assert e.joint == "reach" and "the limit 1270.0 mm" in str(e) and "by up to 230.0 mm" in str(e)


def test_velocity_with_shortest_time(irb6):
    req = JointRequest(np.array([abb(0, 0, 0, 0, 0), abb(90, 0, 0, 0, 0)]), np.array([1.4]),
                       tacc=0.3)
    tr = with_dynamics(irb6, joint_via(req.points, req.times, tacc=0.3))
    e = refusal(irb6, tr)
    assert e.kind == "velocity" and e.joint == "waist"
    assert e.value == pytest.approx(math.radians(90 / 0.8)) and e.limit == irb6.qd_max[0]
    assert e.time == tr.t[np.argmax(np.abs(tr.qd[:, 0]) > irb6.qd_max[0])]
    assert ("joint 'waist' velocity exceeds the limit 95.00 deg/s at t = "
            f"{e.time:.3f} s, by up to 17.50 deg/s (peak 112.50 deg/s)") in str(e)
    assert "shortest time that passes" in str(e)
    with pytest.raises(MotionRefused) as c:
        compute(irb6, req)
    best = c.value.min_time
    # line speed 90°/(T − 2·tacc) = 95°/s  ->  T = 90/95 + 0.6
    assert best == pytest.approx(90 / 95 + 0.6, abs=1.5e-3)
    assert f"shortest time of segment 1 that passes is {best:.3f} s" in str(c.value)
    compute(irb6, JointRequest(req.points, np.array([best]), tacc=0.3))
    with pytest.raises(MotionRefused):
        compute(irb6, JointRequest(req.points, np.array([best - 0.002]), tacc=0.3))


def test_speed_limits_are_in_abb_angles(irb6):
    # shoulder 75 deg/s, upper arm -37.5 deg/s (ABB): the DH elbow angle q3 = a2 - 90 - a3 moves
    # at 112.5 deg/s, over the 100 deg/s limit, but the limit is the ABB axis' and it is fine
    pts = np.array([abb(0, -30, 0, 0, 0), abb(0, 30, -30, 0, 0)])
    tr = joint_via(pts, [1.0], tacc=0.1)
    assert np.degrees(np.abs(tr.qd[:, 2]).max()) > 110.0
    check(irb6, tr)


def test_acceleration_names_the_segment(irb6):
    pts = np.array([abb(0, 0, 0, 0, 0), abb(10, 0, 0, 0, 0), abb(70, 0, 0, 0, 0)])
    req = JointRequest(pts, np.array([2.0, 1.0]), tacc=0.1)
    with pytest.raises(MotionRefused) as c:
        compute(irb6, req)
    e = c.value
    assert e.kind == "acceleration" and e.joint == "waist" and 1.8 < e.time < 2.2
    assert "deg/s²" in str(e) and "segment 2" in str(e)
    passing = JointRequest(pts, np.array([2.0, e.min_time]), tacc=0.1)
    compute(irb6, passing)


def _weak(puma, tau_max):
    return Robot.from_dyn(puma.dyn, names=puma.names, qlim=puma.qlim, qd_max=puma.qd_max,
                          qdd_max=puma.qdd_max, tau_max=tau_max, name="weak puma")


def test_torque_with_shortest_time(puma):
    pts = np.array([PUMA_Q0, PUMA_Q0 + [1.0, 0.6, 0.6, 0, 0, 0]])
    slow = compute(puma, JointRequest(pts, np.array([10.0])), check=False)
    weak = _weak(puma, np.abs(slow.tau).max(axis=0) * 1.1 + 1e-3)
    req = JointRequest(pts, np.array([1.5]))
    with pytest.raises(MotionRefused) as c:
        compute(weak, req)
    e = c.value
    assert e.kind == "torque" and "N·m" in str(e) and e.min_time is not None
    assert abs(e.value) > e.limit
    compute(weak, JointRequest(pts, np.array([e.min_time])))
    with pytest.raises(MotionRefused):
        compute(weak, JointRequest(pts, np.array([e.min_time - 0.002])))


def test_torque_over_the_limit_at_rest(puma):
    weak = _weak(puma, [1e3, 5.0, 1e3, 1e3, 1e3, 1e3])   # gravity on the shoulder is ~32 N·m
    pts = np.array([PUMA_Q0, PUMA_Q0 + [0.1, 0, 0, 0, 0, 0]])
    with pytest.raises(MotionRefused) as c:
        compute(weak, JointRequest(pts, np.array([2.0])))
    assert c.value.kind == "torque" and c.value.time == 0.0 and c.value.min_time is None
    assert "even at rest" in str(c.value)


def test_reach():
    st = load("puma560")
    q = np.zeros((3, 6))
    q[2, 0] = np.nan
    tr = Trajectory(np.array([0.0, 0.001, 0.002]), q, np.zeros((3, 6)), np.zeros((3, 6)))
    e = refusal(st, tr)
    assert e.kind == "reach" and e.time == 0.002 and "leaves the workspace" in str(e)


def test_singularity_margins(irb6):
    tr = joint_via([abb(0, 0, 0, 0, 0), abb(0, 0, 30, 0, 0)], [2.0])
    e = refusal(irb6, tr, singular_margin={"elbow": math.radians(70.0)})
    assert e.kind == "singularity" and e.joint == "elbow" and e.value < e.limit
    assert "the elbow singularity" in str(e) and "70.00 deg" in str(e)
    e = refusal(irb6, tr, singular_margin={"shoulder axis": 0.9})
    assert e.time == 0.0 and "shoulder axis singularity" in str(e) and "900.0 mm" in str(e)
    check(irb6, tr, singular_margin={"elbow": math.radians(5.0), "shoulder axis": 0.05})
    check(irb6, tr)     # joint motions are not singularity-tested by default


def test_manipulability(puma):
    q0 = PUMA_Q0.copy()
    q1 = q0 + [0, 0, 0, 0, -1.5, 0]          # the wrist passes q5 = 0
    tr = joint_via([q0, q1], [2.0])
    e = refusal(puma, tr, singular_margin={"manipulability": 1e-3})
    i = int(round(e.time / 0.001))
    assert e.kind == "singularity" and puma.manipulability(tr.q[i]) < 1e-3
    assert puma.manipulability(tr.q[i - 1]) >= 1e-3 and "manipulability" in str(e)


def test_earliest_violation_wins(irb6):
    # velocity exceeded early, the position limit only later
    tr = joint_via([abb(0, 0, 0, 0, 0), abb(0, 0, 60, 0, 0)], [0.8])
    e = refusal(irb6, tr)
    assert e.kind == "velocity" and e.joint == "elbow"


def test_bad_arguments(irb6, puma):
    tr = joint_via([PUMA_Q0, PUMA_Q0], [1.0])
    with pytest.raises(InputError):
        check(irb6, tr)
    with pytest.raises(InputError):
        check(puma, tr, singular_margin=0.1)


def test_limit_map_matches_the_robot_layer(irb6, puma):
    from robolang.motion.check import limit_map
    qd = np.random.default_rng(0).normal(size=(7, 5))
    np.testing.assert_allclose(qd @ limit_map(irb6).T, irb6.limit_rates(qd), atol=1e-12)
    np.testing.assert_allclose(limit_map(puma), np.eye(6), atol=1e-12)
