"""The controller's fallback profiles: synchronised, within limits, exact targets."""

import numpy as np
import pytest
from hypothesis import assume, given, settings, strategies as st

from robolang.errors import InputError, MotionRefused
from robolang.motion import rectangular, trapezoid

SET = settings(max_examples=50, deadline=None)

joints = st.lists(st.floats(-3, 3), min_size=1, max_size=5)


@st.composite
def move(draw):
    q0 = np.array(draw(joints))
    n = q0.size
    step = np.array(draw(st.lists(st.floats(-2, 2), min_size=n, max_size=n)))
    assume(np.all((step == 0) | (np.abs(step) > 1e-9)))   # below 1e-12 a joint does not move
    q1 = q0 + step
    vmax = np.array(draw(st.lists(st.floats(0.5, 3), min_size=n, max_size=n)))
    amax = np.array(draw(st.lists(st.floats(1, 20), min_size=n, max_size=n)))
    return q0, q1, vmax, amax


@SET
@given(move(), st.floats(1.0, 2.0))
def test_trapezoid(m, stretch):
    q0, q1, vmax, amax = m
    fast = trapezoid(q0, q1, qd_max=vmax, qdd_max=amax)
    np.testing.assert_array_equal(fast.q[0], q0)
    np.testing.assert_array_equal(fast.q[-1], q1)
    assert np.all(fast.qd[0] == 0) and np.all(fast.qd[-1] == 0)
    tol = 1 + 1e-9
    assert np.all(np.abs(fast.qd) <= vmax * tol) and np.all(np.abs(fast.qdd) <= amax * tol)
    delta = q1 - q0
    if np.any(delta != 0):
        # synchronised: one path coordinate for all joints (a straight line in joint space)
        j = int(np.argmax(np.abs(delta)))
        sigma = (fast.q[:, j] - q0[j]) / delta[j]
        np.testing.assert_allclose(fast.q, q0 + sigma[:, None] * delta, atol=1e-12)
        # fastest: some joint reaches its speed or its acceleration limit
        used = max(np.max(np.abs(fast.qd) / vmax), np.max(np.abs(fast.qdd) / amax))
        assert used > 1 - 1e-9
        slow = trapezoid(q0, q1, qd_max=vmax, qdd_max=amax, time=fast.duration * stretch)
        assert slow.t[-1] == fast.duration * stretch
        np.testing.assert_array_equal(slow.q[-1], q1)
        assert np.all(np.abs(slow.qd) <= vmax * tol) and np.all(np.abs(slow.qdd) <= amax * tol)
        # positions follow the velocity profile
        np.testing.assert_allclose(np.diff(slow.q, axis=0),
                                   0.5 * (slow.qd[1:] + slow.qd[:-1]) * np.diff(slow.t)[:, None],
                                   atol=np.max(amax) * 1e-6 + 1e-12)   # a·dt² at a kink


def test_triangle_when_short():
    tr = trapezoid([0.0], [0.1], qd_max=[2.0], qdd_max=[1.0])
    assert tr.duration == pytest.approx(2 * np.sqrt(0.1))
    assert tr.qd.max() == pytest.approx(np.sqrt(0.1), rel=1e-3) and tr.qd.max() < 2.0
    full = trapezoid([0.0], [10.0], qd_max=[2.0], qdd_max=[1.0])
    assert full.duration == pytest.approx(10 / 2 + 2 / 1)
    assert full.qd.max() == pytest.approx(2.0)


def test_too_short_time_is_refused_with_min_time():
    with pytest.raises(MotionRefused) as e:
        trapezoid([0.0, 0.0], [1.0, 3.0], qd_max=[1.0, 1.0], qdd_max=[10.0, 10.0], time=2.0)
    assert e.value.min_time == pytest.approx(3.1, abs=1e-3)
    assert "shortest time that passes is 3.100 s" in str(e.value)
    trapezoid([0.0, 0.0], [1.0, 3.0], qd_max=[1.0, 1.0], qdd_max=[10.0, 10.0],
              time=e.value.min_time)
    with pytest.raises(MotionRefused) as e:
        rectangular([0.0], [2.0], qd_max=[1.0], time=1.0)
    assert e.value.min_time == pytest.approx(2.0)


@SET
@given(move())
def test_rectangular(m):
    q0, q1, vmax, _ = m
    tr = rectangular(q0, q1, qd_max=vmax)
    np.testing.assert_array_equal(tr.q[-1], q1)
    assert np.all(np.abs(tr.qd) <= vmax * (1 + 1e-9))
    if np.any(q1 != q0):
        assert np.max(np.abs(tr.qd) / vmax) == pytest.approx(1.0)
        assert np.all(tr.qd[-1] == 0)


def test_no_motion_and_bad_input():
    tr = trapezoid([1.0, 2.0], [1.0, 2.0], qd_max=1.0, qdd_max=1.0)
    assert len(tr) == 1 and tr.duration == 0.0
    with pytest.raises(InputError):
        trapezoid([0.0], [1.0], qd_max=[0.0], qdd_max=[1.0])
    with pytest.raises(InputError):
        trapezoid([0.0], [np.inf], qd_max=[1.0], qdd_max=[1.0])
    with pytest.raises(InputError):
        rectangular([0.0, 1.0], [1.0], qd_max=1.0)
