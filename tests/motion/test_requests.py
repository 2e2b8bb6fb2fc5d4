"""Requests, their canonical array form, compute, with_dynamics, the thesis example,
and the size bounds (sample count, dt range) checked before anything is allocated."""

import time
import tracemalloc

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from robolang.errors import InputError, MotionRefused
from robolang.motion import (CartesianRequest, CircularRequest, JointRequest, compute,
                             joint_via, request_from_arrays, request_to_arrays, trapezoid,
                             with_dynamics)
from robolang.motion.requests import MAX_DT, MAX_SAMPLES, MIN_DT, request_samples
from robolang.motion.trajectory import sample_count, sample_times

from .conftest import EXAMPLE, PUMA_Q0, irb6_target


def requests(puma):
    T0 = puma.fkine(PUMA_Q0)
    T1, T2 = T0.copy(), T0.copy()
    T1[:3, 3] += [0.05, 0.05, 0.0]
    T2[:3, 3] += [0.1, 0.0, 0.02]
    return [JointRequest([PUMA_Q0, PUMA_Q0 + 0.1], [1.0]),
            CartesianRequest(np.array([T0, T1, T2]), [1.0, 1.0], PUMA_Q0, tacc=0.1),
            CircularRequest(np.array([T0, T1, T2]), 2.0, PUMA_Q0)]


def test_canonical_round_trip(puma):
    for req in requests(puma):
        kind, params, arrays = request_to_arrays(req)
        assert list(params) == sorted(params) and list(arrays) == sorted(arrays)
        assert all(isinstance(v, float) for v in params.values())
        for a in arrays.values():
            assert a.dtype == np.float64 and a.flags.c_contiguous
        back = request_from_arrays(kind, params, arrays)
        k2, p2, a2 = request_to_arrays(back)
        assert (k2, p2) == (kind, params) and list(a2) == list(arrays)
        for name in arrays:
            np.testing.assert_array_equal(a2[name], arrays[name])
        # and it plans to the same trajectory
        np.testing.assert_array_equal(compute(puma, back).q, compute(puma, req).q)


@pytest.mark.parametrize("kind, params, arrays, msg", [
    ("spline", {}, {}, "unknown request kind"),
    ("joint", {"tacc": 0.2}, {"points": np.zeros((2, 6))}, "missing fields"),
    ("joint", {"speed": 1.0}, {"points": np.zeros((2, 6)), "times": np.ones(1)}, "unknown"),
    ("joint", {}, {"points": np.zeros((3, 6)), "times": np.ones(1)}, "shape"),
    ("joint", {}, {"points": np.zeros((2, 6)), "times": np.array([np.nan])}, "NaN"),
    ("joint", {"dt": -1.0}, {"points": np.zeros((2, 6)), "times": np.ones(1)}, "positive"),
    ("joint", {}, {"points": [[0.0], [1.0]], "times": np.ones(1)}, "numpy array"),
    ("circular", {"time": 1.0}, {"poses": np.zeros((2, 4, 4)), "q0": np.zeros(6)}, "shape"),
])
def test_from_arrays_validates(kind, params, arrays, msg):
    with pytest.raises(InputError, match=msg):
        request_from_arrays(kind, params, arrays)


def test_requests_are_immutable(puma):
    req = requests(puma)[0]
    with pytest.raises(ValueError):
        req.points[0, 0] = 1.0
    with pytest.raises(AttributeError):
        req.tacc = 0.1


def test_with_dynamics_is_rne_and_fkine(puma):
    tr = with_dynamics(puma, joint_via([PUMA_Q0, PUMA_Q0 + 0.3], [1.5]))
    np.testing.assert_array_equal(
        tr.tau, puma.rne(tr.q, tr.qd, tr.qdd, armature=True, friction=True))
    np.testing.assert_array_equal(tr.T, puma.fkine(tr.q))


def test_thesis_example_program_computes_and_checks(irb6):
    """programs/thesis.rob: JVIA, JPOS, CVIA, CPOS from home, inside the IRB-6's limits."""
    home = irb6.home()
    q = [irb6.ikine(irb6_target(irb6, *tg), q0=home) for tg in EXAMPLE[:2]]
    jpos = compute(irb6, JointRequest(np.array([home, q[0], q[1]]), [2.0, 3.0]))
    np.testing.assert_array_equal(jpos.q[-1], q[1])
    assert jpos.t[-1] == 5.0 and jpos.tau.shape == (5001, 5) and jpos.T.shape == (5001, 4, 4)
    poses = np.array([jpos.T[-1], irb6_target(irb6, *EXAMPLE[2]), irb6_target(irb6, *EXAMPLE[3])])
    cpos = compute(irb6, CartesianRequest(poses, [1.0, 4.0], jpos.q[-1]))
    np.testing.assert_allclose(cpos.T[-1][:3, 3], poses[-1][:3, 3], atol=1e-12)
    assert cpos.t[-1] == 5.0
    # feedforward torques hold the arm against gravity at the end
    np.testing.assert_allclose(cpos.tau[-1], irb6.gravload(cpos.q[-1]), atol=1e-9)


# --------------------------------------------------------------------------- size bounds

@settings(max_examples=60, deadline=None)
@given(steps=st.floats(0.0, 2e4), dt=st.floats(MIN_DT, MAX_DT))
def test_sample_count_is_the_length_of_sample_times(steps, dt):
    T = steps * dt
    assert sample_count(T, dt) == len(sample_times(T, dt))


def _refused_cheaply(call, match):
    """``call()`` raises InputError matching ``match`` in < 50 ms, allocating < 1 MB."""
    tracemalloc.start()
    start = time.perf_counter()
    try:
        with pytest.raises(InputError, match=match) as info:
            call()
        seconds = time.perf_counter() - start
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert seconds < 0.05 and peak < 1e6, (seconds, peak)
    return str(info.value)


def test_huge_motion_is_refused_before_allocating(puma):
    req = JointRequest([PUMA_Q0, PUMA_Q0 + 0.1], [1e5])
    assert request_samples(req) == 100_000_001
    msg = _refused_cheaply(lambda: compute(puma, req), "needs 100,000,001 samples")
    assert "motion of 100000 s at dt 0.001 s" in msg and f"at most {MAX_SAMPLES:,}" in msg
    assert "split it" in msg and "larger dt" in msg
    # overflowing and absurd totals are refused the same way, never an OverflowError
    for times in ([1e308, 1e308], [1e300]):
        req = JointRequest([PUMA_Q0] * 3 if len(times) == 2 else [PUMA_Q0] * 2, times)
        _refused_cheaply(lambda: compute(puma, req), "samples; at most")
    # every planner (also the controller's fallback profiles) goes through sample_times
    _refused_cheaply(lambda: sample_times(1e5, 1e-3), "100,000,001 samples")
    _refused_cheaply(lambda: joint_via([PUMA_Q0, PUMA_Q0 + 0.1], [1e6]), "samples")
    _refused_cheaply(lambda: trapezoid(PUMA_Q0, PUMA_Q0 + 0.1, qd_max=puma.qd_max,
                                       qdd_max=puma.qdd_max, time=1e9), "samples")


def test_circular_and_cartesian_sizes_count_too(puma):
    cart, circ = requests(puma)[1:]
    assert request_samples(cart) == 2001 and request_samples(circ) == 2001
    _refused_cheaply(lambda: compute(puma, cart, max_samples=2000), "2,001 samples")
    _refused_cheaply(lambda: compute(puma, circ, max_samples=2000), "2,001 samples")


@pytest.mark.parametrize("dt, ok", [(1e-9, False), (MIN_DT * 0.99, False), (MIN_DT, True),
                                    (MAX_DT, True), (0.5, False)])
def test_dt_must_lie_in_its_range(dt, ok):
    make = lambda: JointRequest([PUMA_Q0, PUMA_Q0 + 0.1], [1.0], dt=dt)  # noqa: E731
    if ok:
        assert make().dt == dt
    else:
        with pytest.raises(InputError, match=r"dt must be between 1e-05 s and 0\.1 s"):
            make()
    kind, params, arrays = request_to_arrays(JointRequest([PUMA_Q0, PUMA_Q0 + 0.1], [1.0]))
    if not ok:
        with pytest.raises(InputError, match="dt must be between"):
            request_from_arrays(kind, {**params, "dt": dt}, arrays)


def test_max_samples_is_exact(puma):
    req = JointRequest([PUMA_Q0, PUMA_Q0 + 0.1], [1.0])
    assert len(compute(puma, req, max_samples=1001)) == 1001
    _refused_cheaply(lambda: compute(puma, req, max_samples=1000),
                     "needs 1,001 samples; at most 1,000 are allowed")
    kind, params, arrays = request_to_arrays(req)
    assert request_from_arrays(kind, params, arrays, max_samples=1001).times[0] == 1.0
    with pytest.raises(InputError, match="at most 1,000"):
        request_from_arrays(kind, params, arrays, max_samples=1000)
    big = request_to_arrays(JointRequest([PUMA_Q0, PUMA_Q0 + 0.1], [2500.0]))
    with pytest.raises(InputError, match=f"at most {MAX_SAMPLES:,}"):  # the default bound
        request_from_arrays(*big)
    for bad in (0, -5, 1.5, True, "10"):
        with pytest.raises(InputError, match="max_samples"):
            compute(puma, req, max_samples=bad)


def test_the_shortest_time_search_stays_within_the_limit(puma):
    lo, hi = puma.qlim
    q0 = 0.5 * (lo + hi)
    q1 = q0.copy()
    q0[0], q1[0] = 0.9 * lo[0], 0.9 * hi[0]  # a 5 rad waist move far too fast
    req = JointRequest(np.array([q0, q1]), [0.8])
    with pytest.raises(MotionRefused) as free:
        compute(puma, req)
    assert free.value.min_time is not None and free.value.min_time > 0.8
    with pytest.raises(MotionRefused, match="within 801 samples") as tight:
        compute(puma, req, max_samples=801)  # no slower motion fits
    assert tight.value.min_time is None and tight.value.kind == free.value.kind


def test_an_ik_step_longer_than_the_motion_is_the_motion(puma):
    T0 = puma.fkine(PUMA_Q0)
    T1 = T0.copy()
    T1[:3, 3] += [0.05, 0.05, 0.0]
    ref = compute(puma, CartesianRequest(np.array([T0, T1]), [1.0], PUMA_Q0, ik_step=1.0))
    for step in (5.0, 1e308):  # 1e308 / dt used to overflow in int(round(...))
        tr = compute(puma, CartesianRequest(np.array([T0, T1]), [1.0], PUMA_Q0, ik_step=step))
        np.testing.assert_array_equal(tr.q, ref.q)


def test_a_request_needs_a_segment_and_numbers_not_booleans():
    """One point and no segment time was an IndexError deep in the planner (a server's
    'internal' error); JSON true was taken as tacc = 1 s."""
    import numpy as np
    import pytest
    from robolang.errors import InputError
    from robolang.motion import JointRequest
    with pytest.raises(InputError, match="at least one segment"):
        JointRequest(np.zeros((1, 5)), np.zeros(0))
    with pytest.raises(InputError, match="tacc must be a number"):
        JointRequest(np.zeros((2, 5)), [1.0], tacc=True)
