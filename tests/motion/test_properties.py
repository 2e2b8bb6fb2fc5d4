"""Property tests of the Cartesian planners (IRB-6 closed-form IK: fast enough for hypothesis)."""

import numpy as np
from hypothesis import assume, given, settings, strategies as st

from robolang.motion import cartesian_via
from robolang.motion.cartesian import arc_geometry, arc_poses

from .test_cartesian import assert_on_lines

SET = settings(max_examples=15, deadline=None)

targets = st.tuples(st.floats(0.55, 0.95), st.floats(-0.3, 0.3), st.floats(0.8, 1.25),
                    st.floats(-20, 20), st.floats(-90, 90))


@SET
@given(st.lists(targets, min_size=2, max_size=3),
       st.lists(st.integers(60, 200), min_size=2, max_size=2),
       st.sampled_from([0.1, 0.2]))
def test_irb6_lines_are_straight_and_end_exactly(irb6, tgs, ticks, tacc):
    poses = np.array([irb6.target_to_pose(np.array(tg[:3]), np.radians(tg[3]), np.radians(tg[4]))
                      for tg in tgs])
    times = np.array(ticks[:len(tgs) - 1]) / 100.0 * 2
    q0 = irb6.ikine(poses[0], q0=irb6.home())
    poses[0] = irb6.fkine(q0)
    tr = cartesian_via(irb6, poses, times, q0=q0, tacc=tacc)
    P = irb6.fkine(tr.q)[:, :3, 3]
    assert_on_lines(P, tr.t, poses, times, tacc)
    np.testing.assert_allclose(P[-1], poses[-1, :3, 3], atol=1e-9)
    assert tr.t[-1] == times.sum()
    assert np.all(tr.qd[[0, -1]] == 0) and np.all(tr.qdd[[0, -1]] == 0)


pts = st.lists(st.floats(-1, 1), min_size=3, max_size=3)


@settings(max_examples=60, deadline=None)
@given(pts, pts, pts, st.floats(1.0, 3.0))
def test_arcs_lie_on_their_circle(a, b, c, time):
    p = [np.array(x) for x in (a, b, c)]
    area = np.linalg.norm(np.cross(p[1] - p[0], p[2] - p[0]))
    side = max(np.linalg.norm(p[1] - p[0]), np.linalg.norm(p[2] - p[0]), 1e-9)
    assume(area >= 1e-2 * side * side)          # (nearly) collinear: refused elsewhere
    poses = []
    for x in p:
        T = np.eye(4)
        T[:3, 3] = x
        poses.append(T)
    centre, R, u, w, n, sweep = arc_geometry(*p)
    for x in p:
        assert abs(np.linalg.norm(x - centre) - R) < 1e-9 * max(1.0, R)
    t, out = arc_poses(*poses, time, 0.2, 0.001)
    P = out[:, :3, 3]
    np.testing.assert_allclose(np.linalg.norm(P - centre, axis=1), R, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose((P - centre) @ n, 0.0, atol=1e-9 * max(1.0, R))
    step = np.linalg.norm(np.diff(P, axis=0), axis=1)
    assert np.linalg.norm(P - p[1], axis=1).min() <= step.max()       # passes the via
    np.testing.assert_array_equal(P[-1], p[2])
    # travel is monotone along the arc (no reversal): the angle only grows
    ang = np.unwrap(np.arctan2((P - centre) @ w, (P - centre) @ u))
    assert np.all(np.diff(ang) >= -1e-12) and abs(ang[-1] - sweep) < 1e-9
