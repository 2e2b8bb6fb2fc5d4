"""Sampling-independent timing checks and the shortest feasible time (docs/motion.md,
"Shortest feasible time"). Expected values are derived by hand from the IRB-6's limits
(docs/irb6.md: waist 95 °/s, 400 °/s²), never from the code under test."""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings, strategies as st

from robolang.errors import MotionRefused
from robolang.motion import JointRequest, check, compute, joint_via, shortest_time, with_dynamics
from robolang.robot.irb6 import abb_to_dh


def abb(*deg):
    return abb_to_dh(np.radians(np.array(deg, dtype=float)))


def ms_up(x):
    return math.ceil(x * 1000.0 - 1e-9) / 1000.0


def target_q(robot, tg, q0):
    T = robot.target_to_pose(np.array(tg[:3]) / 1000.0, math.radians(tg[3]), math.radians(tg[4]))
    return np.asarray(robot.ikine(T, q0=q0), dtype=float)


def test_named_shortest_time_passes_and_2ms_less_fails(irb6):
    # JPOS 900 0 1000 5 -78, then JPOS 600 550 1150 5 -78: the waist turns atan2(550, 600)
    # on a line of T - 2*tacc (tacc 0.2): 95 deg/s needs T = 42.51°/95 + 0.4 = 0.8475 s
    qa = target_q(irb6, (900, 0, 1000, 5, -78), np.asarray(irb6.home(), float))
    qb = target_q(irb6, (600, 550, 1150, 5, -78), qa)
    waist = math.degrees(math.atan2(550, 600))
    expected = ms_up(waist / 95.0 + 0.4)
    assert expected == 0.848
    pts = np.stack([qa, qb])
    for too_short in (0.05, 0.8):       # the tacc rule's 0.8 s is not enough: too fast
        with pytest.raises(MotionRefused) as e:
            compute(irb6, JointRequest(pts, [too_short]))
        assert e.value.min_time == pytest.approx(expected)
        assert f"the shortest time of segment 1 that passes is {expected:.3f} s" in str(e.value)
    compute(irb6, JointRequest(pts, [expected]))
    with pytest.raises(MotionRefused) as e:
        compute(irb6, JointRequest(pts, [expected - 0.002]))
    assert e.value.kind == "velocity" and e.value.joint == "waist"


def test_peak_acceleration_between_samples_is_refused(irb6):
    # dt 0.08 s, tacc 0.1 s: the start blend [0, 0.2] is sampled at h = 0.4 and 0.8 only,
    # where 3·Δv·h(1-h)/tacc is 0.96 and 0.64 of its peak ¾·Δv/tacc. A line speed of
    # 55 deg/s peaks at 412.5 deg/s² > 400: the samples show 396 deg/s² (and 264)
    T = 2.0
    tacc, dt = 0.1, 0.08
    dist = 55.0 * (T - 2 * tacc)
    req = JointRequest(np.array([abb(0, 0, 0, 0, 0), abb(dist, 0, 0, 0, 0)]), [T], tacc=tacc,
                       dt=dt)
    tr = with_dynamics(irb6, joint_via(req.points, req.times, tacc=tacc, dt=dt))
    sampled = np.degrees(np.abs(irb6.limit_rates(tr.qdd)[:, 0]).max())
    assert sampled < 400.0 < 0.75 * 55.0 / tacc
    with pytest.raises(MotionRefused) as e:
        compute(irb6, req)
    assert e.value.kind == "acceleration" and e.value.joint == "waist"
    assert math.degrees(e.value.value) == pytest.approx(412.5)


def test_two_sample_motion_is_refused_by_the_rest_bounds(irb6):
    # 0.0006 s at 1 kHz: two samples, both at rest. Any motion moving the waist 40° in
    # 0.0006 s reaches at least 40/0.0006 deg/s
    tr = with_dynamics(irb6, joint_via([abb(0, 0, 0, 0, 0), abb(40, 0, 0, 0, 0)], [0.0006],
                                       tacc=0.0001))
    assert len(tr) == 2 and not tr.qd.any()
    with pytest.raises(MotionRefused) as e:
        check(irb6, tr)
    assert e.value.kind == "velocity" and e.value.joint == "waist"
    assert math.degrees(e.value.value) == pytest.approx(40 / 0.0006)


def test_segment_shorter_than_four_servo_periods(irb6):
    q = abb(0, 0, 0, 0, 0)
    req = JointRequest(np.stack([q, q, q, q]), [1.0, 0.003, 1.0], tacc=0.001)
    with pytest.raises(MotionRefused) as e:
        compute(irb6, req)
    assert e.value.kind == "tacc" and "4 servo periods" in str(e.value)
    assert e.value.min_time == pytest.approx(0.004)
    with pytest.raises(MotionRefused) as e:
        compute(irb6, JointRequest(np.stack([q, q]), [1.0], tacc=0.0001))
    assert "the smallest tacc that passes is 0.001 s" in str(e.value)


def test_exact_target_on_a_limit_passes_and_excess_never_prints_zero(irb6):
    check(irb6, with_dynamics(irb6, joint_via([abb(0, 0, 0, 0, 0), abb(0, 0, 40, 0, 0)], [3.0])))
    over = with_dynamics(irb6, joint_via([abb(0, 0, 0, 0, 0), abb(0, 0, 40.00001, 0, 0)], [3.0]))
    with pytest.raises(MotionRefused) as e:
        check(irb6, over)
    assert "by up to 1e-05 deg" in str(e.value) and "by up to 0.00" not in str(e.value)


def test_four_segment_shortest_matches_a_hand_derivation(irb6):
    # waist only, tacc 0.15 s: points -90, -42, 6, 36, 84 deg; segments 1, 2, 4 run their
    # lines at 60 deg/s (48° on lines of 0.95 - 0.15, 0.8 and 0.95 - 0.15 s). Segment 3
    # (30°) is free: 95 deg/s needs T3 >= 30/95 = 0.3158 s (above the 2·tacc rule, 0.3 s);
    # every blend then stays below 400 deg/s²: 0.75·60/0.15 = 300, 0.75·35/0.15 = 175
    pts = np.array([abb(a, 0, 0, 0, 0) for a in (-90, -42, 6, 36, 84)])
    req = JointRequest(pts, [0.95, 0.8, 0.1, 0.95], tacc=0.15)
    times, chosen = shortest_time(irb6, req, 2)
    expected = ms_up(30 / 95)
    assert expected > 0.3 and 0.75 * 60 / 0.15 < 400 and 0.75 * 35 / 0.15 < 400
    assert chosen == (2,) and times[2] == pytest.approx(expected)
    compute(irb6, JointRequest(pts, times, tacc=0.15))
    t2 = times.copy()
    t2[2] -= 0.002
    with pytest.raises(MotionRefused):
        compute(irb6, JointRequest(pts, t2, tacc=0.15))


def test_several_free_segments_pass(irb6):
    pts = np.array([abb(a, 0, 0, 0, 0) for a in (0, 40, 80)])
    req = JointRequest(pts, [1.0, 1.0], tacc=0.2)
    times, chosen = shortest_time(irb6, req, [0, 1])
    assert chosen == (0, 1)
    compute(irb6, JointRequest(pts, times, tacc=0.2))


@pytest.mark.parametrize("seed", range(8))
def test_closed_form_refusal_agrees_with_a_fine_sampling(irb6, seed):
    # a second implementation of the same verdict: Paul's motion sampled at 10 kHz and the
    # sampled check; the closed form must name the same kind and joint, a peak at least the
    # sampled one (equal to 0.1 %), and a start time within one fine sample
    rng = np.random.default_rng(seed)
    lo, hi = np.degrees(irb6.qlim) * 0.7
    pts = np.stack([abb(*rng.uniform(lo, hi)), abb(*rng.uniform(lo, hi))])
    req = JointRequest(pts, [0.9], dt=0.001)
    fine = with_dynamics(irb6, joint_via(pts, [0.9], dt=1e-4))
    verdicts = []
    for run in (lambda: check(irb6, fine), lambda: compute(irb6, req)):
        try:
            run()
            verdicts.append(None)
        except MotionRefused as exc:
            verdicts.append(exc)
    s, c = verdicts
    assert (s is None) == (c is None)          # both pass, or both refuse ...
    if c is not None:
        assert (c.kind, c.joint) == (s.kind, s.joint)   # ... for the same reason
    if c is not None and c.kind in ("velocity", "acceleration"):
        assert abs(c.value) >= abs(s.value) * (1 - 1e-9)
        assert abs(c.value) == pytest.approx(abs(s.value), rel=1e-3)
        assert abs(c.time - s.time) <= 1.5e-4


def test_torque_bound_skips_sampling_torques_when_they_cannot_decide(irb6, monkeypatch):
    # the four-segment waist motion above: peaks 95 deg/s and 300 deg/s² on the waist alone,
    # whose torque bound (robot.torque_bound) stays within every tau_max, so the search
    # answers without one rne call and with the time the kinematic bound gives
    pts = np.array([abb(a, 0, 0, 0, 0) for a in (-90, -42, 6, 36, 84)])
    req = JointRequest(pts, [0.95, 0.8, 0.1, 0.95], tacc=0.15)

    def no_rne(*args, **kwargs):
        raise AssertionError("rne called")
    monkeypatch.setattr(irb6, "rne", no_rne)
    times, _ = shortest_time(irb6, req, 2)
    assert times[2] == pytest.approx(ms_up(30 / 95))


def test_torque_bound_does_not_change_the_answer(irb6):
    # the same searches with the bound hidden (every torque sampled) find the same times
    class Sampled:
        def __init__(self, robot):
            self._r = robot

        def __getattr__(self, name):
            if name == "torque_bound":
                raise AttributeError(name)
            return getattr(self._r, name)
    rng = np.random.default_rng(7)
    lo, hi = np.degrees(irb6.qlim) * 0.8
    for _ in range(4):
        A, B = rng.uniform(lo, hi), rng.uniform(lo, hi)
        req = JointRequest(np.stack([abb(*A), abb(*B)]), [1.0], tacc=0.2)
        a, _ = shortest_time(irb6, req, 0)
        b, _ = shortest_time(Sampled(irb6), req, 0)
        assert a[0] == b[0]


@settings(max_examples=200, deadline=None)
@given(lo=st.integers(1, 2000), step=st.integers(0, 5000), alpha=st.floats(-1.0, 3.0),
       beta=st.floats(-5.0, 50.0), noise=st.floats(0.0, 1.0), seed=st.integers(0, 1000))
def test_guided_bracket_finds_what_bisection_finds(lo, step, alpha, beta, noise, seed):
    # any monotone pass/fail rule on the 1 ms grid, margins that are only a guide (here a
    # noisy α + β/x² fit, sometimes useless): the guided search returns the bisection's time
    from robolang.motion.shortest import _bracket, _bracket_guided
    first = lo + step                         # the first passing grid point, in ms
    rng = np.random.default_rng(seed)

    def passes(x):
        return round(x * 1000) >= first

    def with_margin(x):
        r = alpha + beta / (x * x) + noise * rng.standard_normal()
        return passes(x), (math.inf if rng.random() < 0.05 else r)
    assume(first <= 64 * lo)
    assert _bracket_guided(with_margin, lo / 1000) == pytest.approx(_bracket(passes, lo / 1000))


def test_torque_decided_time_takes_few_torque_evaluations(irb6, monkeypatch):
    # drives at 30 %: torque decides segment 3. Bisection after 1.5x growth needed 12
    # evaluations of the segment's samples here; the margin-guided search needs at most 8,
    # and finds the same time (0.476 s, the first on the grid whose torques pass)
    from dataclasses import replace
    from robolang.motion import shortest as S
    from robolang.robot.irb6 import IRB6
    meta, arrays = irb6.to_arrays()
    weak = IRB6.from_arrays(meta, dict(arrays, tau_max=np.asarray(arrays["tau_max"]) * 0.3))
    pts = np.array([abb(a, 0, 0, 0, 0) for a in (-90, -42, 6, 36, 84)])
    req = JointRequest(pts, [2.0, 2.0, 0.1, 2.0], tacc=0.15)
    calls = []
    real = S._torque_margin

    def counted(*args):
        calls.append(1)
        return real(*args)
    monkeypatch.setattr(S, "_torque_margin", counted)
    times, _ = shortest_time(weak, req, 2)
    assert len(calls) <= 8
    t2 = times.copy()
    t2[2] -= 0.001
    compute(weak, replace(req, times=times))
    with pytest.raises(MotionRefused):
        compute(weak, replace(req, times=t2))
