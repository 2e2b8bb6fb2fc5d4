"""Paul's joint-space via motion: timing, continuity, rest, the 3/16 corner rule."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from robolang.errors import InputError, MotionRefused
from robolang.motion import joint_via

SET = settings(max_examples=40, deadline=None)


@st.composite
def via_motion(draw):
    k = draw(st.integers(1, 4))
    n = draw(st.integers(1, 3))
    pts = np.array(draw(st.lists(st.lists(st.floats(-2, 2), min_size=n, max_size=n),
                                 min_size=k + 1, max_size=k + 1)))
    times = np.array(draw(st.lists(st.integers(100, 300), min_size=k, max_size=k))) / 100.0
    tacc = draw(st.sampled_from([0.05, 0.1, 0.2, 0.25]))
    return pts, times, tacc


def line_velocities(pts, times, tacc):
    s = np.concatenate([[0.0], np.cumsum(times)])
    s[0] += tacc
    s[-1] -= tacc
    V = np.zeros((len(times) + 2, pts.shape[1]))
    V[1:-1] = np.diff(pts, axis=0) / np.diff(s)[:, None]
    return s, V


@SET
@given(via_motion())
def test_rest_end_points_and_duration(m):
    pts, times, tacc = m
    tr = joint_via(pts, times, tacc=tacc)
    assert tr.t[0] == 0.0 and tr.t[-1] == times.sum()
    np.testing.assert_array_equal(tr.q[0], pts[0])
    np.testing.assert_array_equal(tr.q[-1], pts[-1])
    for i in (0, -1):
        assert np.all(tr.qd[i] == 0) and np.all(tr.qdd[i] == 0)
    assert np.allclose(np.diff(tr.t[:-1]), 0.001)
    assert tr.tau is None and tr.T is None


@SET
@given(via_motion())
def test_continuity_bounded_by_next_derivative(m):
    pts, times, tacc = m
    tr = joint_via(pts, times, tacc=tacc)
    s, V = line_velocities(pts, times, tacc)
    dv = np.abs(np.diff(V, axis=0)).max()
    jerk = 1.5 * dv / tacc ** 2            # max |d qdd/dt| of the quartic
    h = np.diff(tr.t)[:, None]
    eps = 1e-9
    assert np.all(np.abs(np.diff(tr.q, axis=0)) <= h * np.abs(tr.qd).max() + eps)
    assert np.all(np.abs(np.diff(tr.qd, axis=0)) <= h * np.abs(tr.qdd).max() + eps)
    assert np.all(np.abs(np.diff(tr.qdd, axis=0)) <= h * jerk * (1 + 1e-9) + eps)
    # velocity and acceleration are the derivatives of the positions
    cq = (tr.q[2:-1] - tr.q[:-3]) / 0.002
    assert np.allclose(cq, tr.qd[1:-2], atol=1e-6 * (1 + jerk))


@SET
@given(via_motion())
def test_corner_rule_and_straight_parts(m):
    pts, times, tacc = m
    tr = joint_via(pts, times, tacc=tacc)
    s, V = line_velocities(pts, times, tacc)
    for i in range(1, len(times)):        # via points: passed at the cumulative time
        j = int(round(s[i] / 0.001))
        assert tr.t[j] == pytest.approx(s[i])
        np.testing.assert_allclose(tr.q[j] - pts[i], 3 / 16 * tacc * (V[i + 1] - V[i]),
                                   atol=1e-12)
    # straight parts: on the line through the corners, zero acceleration
    c = np.argmin(np.abs(tr.t[:, None] - s[None, :]), axis=1)
    straight = np.abs(tr.t - s[c]) > tacc + 1e-9
    seg = np.searchsorted(s, tr.t[straight]) - 1
    line = pts[seg] + V[seg + 1] * (tr.t[straight] - s[seg])[:, None]
    np.testing.assert_allclose(tr.q[straight], line, atol=1e-12)
    assert np.all(tr.qdd[straight] == 0)
    # rest transitions lie in [0, 2 tacc] and [T - 2 tacc, T]
    moving = np.any(tr.qd != 0, axis=1)
    if np.any(pts[1] != pts[0]):
        assert moving[1]
    T = times.sum()
    assert np.all(np.abs(tr.qdd[(tr.t > 2 * tacc + 1e-9) & (tr.t < s[1] - tacc - 1e-9)]) == 0)
    assert np.all(np.abs(tr.qdd[(tr.t < T - 2 * tacc - 1e-9) & (tr.t > s[-2] + tacc + 1e-9)]) == 0)


def test_single_segment_never_exceeds_line_speed():
    # mstraj's first/last blends overshoot the line speed; Paul's quartic does not
    tr = joint_via([[0.0], [1.0]], [2.0], tacc=0.3)
    v_line = 1.0 / (2.0 - 2 * 0.3)
    assert tr.qd.max() == pytest.approx(v_line, rel=1e-12)
    assert np.all(tr.qd <= v_line * (1 + 1e-12))
    assert np.all(tr.qd >= 0)


def test_tacc_too_long_says_the_largest_that_fits():
    with pytest.raises(MotionRefused) as e:
        joint_via([[0.0], [1.0], [2.0], [0.0]], [1.5, 0.5, 1.5], tacc=0.3)
    assert e.value.kind == "tacc"
    assert e.value.limit == pytest.approx(0.25)
    assert "segment 2" in str(e.value) and "largest tacc that fits is 0.2500" in str(e.value)
    joint_via([[0.0], [1.0], [2.0], [0.0]], [1.5, 0.5, 1.5], tacc=0.25)  # fits exactly
    with pytest.raises(MotionRefused, match="0.2500"):
        joint_via([[0.0], [1.0]], [1.0], tacc=0.26)   # one segment needs 4 tacc


@pytest.mark.parametrize("points, times, msg", [
    ([[0.0], [np.nan]], [1.0], "NaN"),
    ([[0.0], [1.0]], [1.0, 2.0], "shape"),
    ([[0.0], [1.0]], [-1.0], "positive"),
    ([[0.0], [1.0]], [], "at least one"),
    ("ab", [1.0], "numeric"),
])
def test_bad_input(points, times, msg):
    with pytest.raises(InputError, match=msg):
        joint_via(points, times)


def test_non_multiple_duration_ends_exactly():
    tr = joint_via([[0.0, 1.0], [1.0, 0.0]], [1.0004], tacc=0.2)
    assert tr.t[-1] == 1.0004 and np.all(np.diff(tr.t) > 0)
    np.testing.assert_array_equal(tr.q[-1], [1.0, 0.0])
