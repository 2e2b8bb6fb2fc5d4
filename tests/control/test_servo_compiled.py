"""The compiled servo loop gives the Python loop's numbers bit for bit, and holds against bad input.

``robolang.control._servoloop`` is optional (README.md, "Set-up"): without a C compiler the
install succeeds and ``ServoLoop`` runs its Python loop. These tests compare the two loops
(``impl="compiled"`` against ``impl="python"``, the reference, itself compared with the
elementwise loop in test_servo_loop.py) on the raw bits of ``q``, ``τ``, the saturation
flags, the stop sample and the final state. In CI (``CI=true``, as .ci/run sets it) a
missing build fails them: the compiled loop must be built and tested there.
"""

import gc
import os
import sys
import tracemalloc

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, assume, example, given, settings, strategies as st

from robolang.control import Plant, ServoLoop, plant_robot, tune_gains
from robolang.control import servo as servo_mod
from robolang.errors import InputError

from .test_servo_loop import _with_dyn, reference_run, stretch

IN_CI = os.environ.get("CI", "").strip().lower() in ("true", "1", "yes")
NOT_BUILT = ("robolang.control._servoloop is not built (it needs a C compiler and Python's "
             "headers: `python setup.py build_ext --inplace`); ServoLoop runs the Python loop")


@pytest.fixture(scope="module")
def compiled():
    """The compiled module; fails in CI when it was not built, else skips."""
    if not servo_mod.compiled_loop_available():
        if IN_CI:
            pytest.fail("CI=true but " + NOT_BUILT + ": .ci/run must build it")
        pytest.skip(NOT_BUILT)
    return servo_mod._servoloop


def bits(a):
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


def both(robot, plant, substeps=2, tau_max=None):
    p = Plant(plant_robot(robot, plant) if isinstance(plant, str) else plant,
              substeps=substeps)
    g = tune_gains(robot)
    tm = robot.tau_max if tau_max is None else tau_max
    return ServoLoop(p, g, tm, impl="python"), ServoLoop(p, g, tm, impl="compiled")


def poller(stop_after):
    if stop_after is None:
        return None
    calls = [0]

    def stop():
        calls[0] += 1
        return calls[0] > stop_after
    return stop


def same(py, cc, x0, q_ref, qd_ref, tau, stop_after=None, nan_ok=False):
    """Run both loops from ``x0``; assert every output bit equal; the compiled run."""
    assert py.impl == "python" and cc.impl == "compiled"
    xa, xb = x0.copy(), x0.copy()
    a = py.run(xa, q_ref, qd_ref, tau, should_stop=poller(stop_after))
    b = cc.run(xb, q_ref, qd_ref, tau, should_stop=poller(stop_after))
    assert b.stopped == a.stopped
    np.testing.assert_array_equal(b.saturated, a.saturated)
    for got, want in ((b.q, a.q), (b.tau, a.tau), (xb, xa)):
        assert got.shape == want.shape
        if nan_ok:   # NaNs compare equal; every other bit must be the same
            np.testing.assert_array_equal(got, want)
            ok = ~np.isnan(want)
            np.testing.assert_array_equal(bits(got)[ok], bits(want)[ok])
        else:
            np.testing.assert_array_equal(bits(got), bits(want))
    return b


@pytest.mark.parametrize("substeps", [1, 2, 3])
@pytest.mark.parametrize("plant", ["masses", "payload", "exact"])
def test_compiled_equals_python_bit_for_bit(compiled, robot, plant, substeps):
    py, cc = both(robot, plant, substeps)
    x0 = np.concatenate([robot.home() + 0.05, np.zeros(robot.n)])
    run = same(py, cc, x0, *stretch(robot))
    assert run.saturated.any() and not run.saturated.all()    # both branches of the clip
    # and both are the elementwise reference
    x = x0.copy()
    q, tau, sat, stopped = reference_run(cc, x, *stretch(robot))
    np.testing.assert_array_equal(bits(run.q), bits(q))
    np.testing.assert_array_equal(bits(run.tau), bits(tau))


def test_asymmetric_coulomb_friction(compiled, robot):
    dyn = robot.dyn.copy()
    dyn[:, 19] = -0.5 * dyn[:, 18]
    plant = plant_robot(robot, _with_dyn(robot, dyn))
    py, cc = both(robot, plant)
    assert not py.plant.symmetric
    x0 = np.concatenate([robot.home(), np.zeros(robot.n)])
    same(py, cc, x0, *stretch(robot, amp=0.05, w=1.0))


@pytest.mark.parametrize("stop_after", [0, 1, 123, 399, 400])
def test_stop_request(compiled, robot, stop_after):
    py, cc = both(robot, "masses")
    x0 = np.concatenate([robot.home() + 0.05, np.zeros(robot.n)])
    run = same(py, cc, x0, *stretch(robot, m=400), stop_after=stop_after)
    assert len(run.q) == min(stop_after, 400)
    assert run.stopped == (stop_after if stop_after < 400 else None)


@pytest.mark.parametrize("zero_limit", [None, 0.0, -0.0])
def test_signed_zeros_and_rest(compiled, robot, zero_limit):
    """At rest on the reference u is exactly ±0; -0.0 in the state and the setpoints; with a
    zero torque limit (±0) the clip meets a zero u at a zero bound: the same signs."""
    tm = np.array(robot.tau_max, dtype=float)
    if zero_limit is not None:
        tm[1] = zero_limit
    py, cc = both(robot, "masses", tau_max=tm)
    home, n, m = robot.home(), robot.n, 50
    rest = np.broadcast_to(home, (m, n)), np.zeros((m, n)), np.zeros((m, n))
    minus = np.full((m, n), -0.0), np.full((m, n), -0.0), np.full((m, n), -0.0)
    for x0, ref in ((np.concatenate([home, np.zeros(n)]), rest),
                    (np.concatenate([home, np.full(n, -0.0)]), rest),
                    (np.zeros(2 * n), minus),
                    (np.full(2 * n, -0.0), minus),
                    (np.full(2 * n, -0.0), rest)):
        run = same(py, cc, x0, *ref)
        assert (run.tau[0] == 0).all() or ref is rest


def test_zero_torque_limit(compiled, robot):
    """τmax = 0 for a joint: u and the bounds all zero, the sign of the clip's zero."""
    tm = np.array(robot.tau_max, dtype=float)
    tm[1] = 0.0
    py, cc = both(robot, "masses", tau_max=tm)
    x0 = np.concatenate([robot.home() + 0.05, np.zeros(robot.n)])
    same(py, cc, x0, *stretch(robot, m=200))


def test_non_finite_state_is_handed_to_the_python_loop(compiled, robot):
    """A NaN feedforward at sample 60 makes the state NaN: the Python loop takes over."""
    py, cc = both(robot, "masses")
    q_ref, qd_ref, tau = stretch(robot, m=120)
    tau = tau.copy()
    tau[60, 2] = np.nan
    x0 = np.concatenate([robot.home() + 0.05, np.zeros(robot.n)])
    with np.errstate(all="ignore"):
        run = same(py, cc, x0, q_ref, qd_ref, tau, nan_ok=True)
        assert np.isnan(run.q[-1]).all() and not np.isnan(run.q[60]).any()
        x0 = x0.copy()
        x0[7] = np.inf                                  # from the first sample
        same(py, cc, x0, q_ref, qd_ref, tau, stop_after=30, nan_ok=True)


def test_empty_stretch(compiled, robot):
    py, cc = both(robot, "masses")
    q_ref, qd_ref, tau = stretch(robot, m=0)
    x0 = np.concatenate([robot.home(), np.ones(robot.n)])
    run = same(py, cc, x0, q_ref, qd_ref, tau)
    assert run.q.shape == (0, robot.n)


@pytest.fixture(scope="module")
def loops(robot):
    """Loop pairs per (plant, substeps), built once for the hypothesis cases."""
    cache = {}

    def get(plant, substeps, zero_joint):
        key = (plant, substeps, zero_joint)
        if key not in cache:
            tm = np.array(robot.tau_max, dtype=float)
            if zero_joint is not None:
                tm[zero_joint] = 0.0
            cache[key] = both(robot, plant, substeps, tau_max=tm)
        return cache[key]
    return get


@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(plant=st.sampled_from(["masses", "payload", "exact"]),
       substeps=st.integers(1, 3),
       m=st.integers(0, 300),
       amp=st.floats(0.0, 1.0),
       w=st.floats(0.1, 30.0),
       ff=st.floats(-2.0, 2.0),
       dq=st.lists(st.floats(-0.3, 0.3), min_size=5, max_size=5),
       dqd=st.lists(st.floats(-2.0, 2.0), min_size=5, max_size=5),
       stop_after=st.none() | st.integers(0, 300),
       zero_joint=st.none() | st.integers(0, 4))
@example(plant="masses", substeps=2, m=10, amp=0.0, w=1.0, ff=0.0, dq=[0.0] * 5,
         dqd=[-0.0] * 5, stop_after=None, zero_joint=None)
def test_hypothesis_compiled_equals_python(compiled, robot, loops, plant, substeps, m, amp, w,
                                           ff, dq, dqd, stop_after, zero_joint):
    assume(robot.n == 5)
    py, cc = loops(plant, substeps, zero_joint)
    q_ref, qd_ref, tau = stretch(robot, m=m, amp=amp, w=w)
    x0 = np.concatenate([robot.home() + np.array(dq), np.array(dqd)])
    same(py, cc, x0, q_ref, qd_ref, ff * tau, stop_after=stop_after)


# -- the module's own checks: bad input raises, nothing leaks -------------------------------

@pytest.fixture
def raw(compiled, robot):
    """A ready ``_servoloop.Loop`` and arrays for one 20-sample stretch."""
    _, cc = both(robot, "masses")
    n, m = robot.n, 20
    q_ref, qd_ref, tau = stretch(robot, m=m)
    g = cc.gains
    c = np.ascontiguousarray(q_ref * g.Kp + qd_ref * (g.Kd + g.Kff) + tau)
    x = np.concatenate([robot.home(), np.zeros(n)])
    return cc, dict(x=x, c=c, tau=np.empty((m, n)), q=np.empty((m, n)), work=np.empty(2 * n))


def call(cc, **kw):
    return cc._compiled.run(kw["x"], kw["c"], kw["tau"], kw["q"], kw["work"],
                            kw.get("should_stop"))


@pytest.mark.parametrize("name,bad,error,words", [
    ("x", np.zeros(10, dtype=np.float32), TypeError, "x must be a float64 array"),
    ("x", np.zeros(9), ValueError, "x has 9 along axis 0, expected 10"),
    ("x", np.zeros((2, 5)), ValueError, "x must have 1 dimension, got 2"),
    ("x", np.zeros(20)[::2], ValueError, "x must be C-contiguous"),
    ("x", [0.0] * 10, TypeError, "x must be a float64 array (got list)"),
    ("x", np.zeros(10).astype(">f8"), TypeError, "native byte order"),
    ("c", np.zeros((20, 4)), ValueError, "c has 4 along axis 1, expected 5"),
    ("c", np.zeros((5, 20)).T, ValueError, "c must be C-contiguous"),
    ("tau", np.zeros((19, 5)), ValueError, "tau has 19 along axis 0, expected 20"),
    ("q", np.zeros((20, 5), dtype=np.int64), TypeError, "q must be a float64 array"),
    ("work", np.zeros(9), ValueError, "work has 9 along axis 0, expected 10"),
    ("x", bytearray(80), TypeError, "x must be a float64 array"),
])
def test_bad_arrays_raise(raw, name, bad, error, words):
    cc, kw = raw
    kw[name] = bad
    with pytest.raises(error) as e:
        call(cc, **kw)
    assert words in str(e.value)


@pytest.mark.parametrize("name", ["x", "tau", "q", "work"])
def test_read_only_outputs_raise(raw, name):
    cc, kw = raw
    kw[name] = kw[name].copy()
    kw[name].flags.writeable = False
    before = kw["x"].copy()
    with pytest.raises(ValueError, match=f"{name} must be writable"):
        call(cc, **kw)
    np.testing.assert_array_equal(kw["x"], before if name != "x" else kw["x"])


def test_shared_memory_raises(raw):
    cc, kw = raw
    big = np.zeros((21, 5))
    kw["tau"], kw["q"] = big[:20], big[1:]
    with pytest.raises(ValueError, match="must not share memory"):
        call(cc, **kw)


def test_memoryview_state_raises(raw):
    """A float64 buffer that is not a numpy array: its slices are copies, refused."""
    cc, kw = raw
    kw["x"] = memoryview(bytearray(80)).cast("d")
    with pytest.raises(TypeError, match="x must be a numpy array"):
        call(cc, **kw)


def test_failing_callables_raise(raw, robot):
    cc, kw = raw
    lp = servo_mod._servoloop.Loop
    base = cc.plant

    def loop_with(tanh=np.tanh, aba=pin.aba):
        g = cc.gains
        return lp(g.Kp, g.Kd, base.viscous, base.coulomb_mean, None, base.inv_eps, cc.lo,
                  cc.hi, base.h, 2, tanh, aba, base.model, base.data)

    def boom(*a):
        raise ArithmeticError("boom")

    for lo_ in (loop_with(tanh=boom), loop_with(aba=boom)):
        with pytest.raises(ArithmeticError, match="boom"):
            lo_.run(kw["x"], kw["c"], kw["tau"], kw["q"], kw["work"])
    for wrong in (lambda *a: np.zeros(3), lambda *a: "abc", lambda *a: np.zeros(5, np.float32),
                  lambda *a: None):
        with pytest.raises((TypeError, ValueError), match="aba's result"):
            loop_with(aba=wrong).run(kw["x"], kw["c"], kw["tau"], kw["q"], kw["work"])
    kw["should_stop"] = boom
    with pytest.raises(ArithmeticError):
        call(cc, **kw)

    class Bad:
        def __bool__(self):
            raise ArithmeticError("no truth")
    kw["should_stop"] = Bad
    with pytest.raises(ArithmeticError, match="no truth"):
        call(cc, **kw)
    kw["should_stop"] = 3
    with pytest.raises(TypeError, match="should_stop must be None or a callable"):
        call(cc, **kw)


def test_reentry_raises(raw):
    cc, kw = raw
    inner = []

    def stop():
        with pytest.raises(RuntimeError, match="not re-entrant"):
            call(cc, **kw)
        inner.append(1)
        return False
    kw2 = dict(kw, should_stop=stop)
    kw["x"] = kw["x"].copy()
    k, stopped = call(cc, **kw2)
    assert k == 20 and not stopped and len(inner) == 20


def test_bad_constructor_arguments(compiled, robot):
    Loop = compiled.Loop
    z = np.zeros(5)
    ok = dict(kp=z, kd=z, viscous=z, coulomb_mean=z, coulomb_skew=None, inv_eps=100.0, lo=-z,
              hi=z, h=5e-4, substeps=2, tanh=np.tanh, aba=pin.aba, model=None, data=None)
    Loop(**ok)
    for change, error, words in [
        (dict(kd=np.zeros(4)), ValueError, "kd has 4 along axis 0, expected 5"),
        (dict(kp=np.zeros(0)), ValueError, "at least one joint"),
        (dict(coulomb_skew=np.zeros(6)), ValueError, "coulomb_skew has 6"),
        (dict(substeps=0), ValueError, "substeps must be >= 1"),
        (dict(tanh=3), TypeError, "callables"),
        (dict(hi=np.zeros(5, np.int32)), TypeError, "hi must be a float64 array"),
        (dict(h="x"), TypeError, "must be real number"),
    ]:
        with pytest.raises(error, match=words):
            Loop(**dict(ok, **change))
    with pytest.raises(RuntimeError, match="not initialised"):
        Loop.__new__(Loop).run(np.zeros(10), np.zeros((1, 5)), np.zeros((1, 5)),
                               np.zeros((1, 5)), np.zeros(10))


def test_no_reference_or_memory_leak(raw):
    """Many calls (and failing calls, and new loops) leave reference counts and memory."""
    cc, kw = raw
    objs = [kw[k] for k in ("x", "c", "tau", "q", "work")]
    plant = cc.plant
    watched = objs + [plant.model, plant.data, np.tanh, pin.aba, True, False]
    x0 = kw["x"].copy()

    def once():
        kw["x"][:] = x0
        call(cc, **kw)
        with pytest.raises(ValueError):
            call(cc, **dict(kw, tau=np.zeros((3, 5))))
        call(cc, **dict(kw, should_stop=lambda: False))
        ServoLoop(plant, cc.gains, cc.hi, impl="compiled")

    for _ in range(50):
        once()
    gc.collect()
    counts = [sys.getrefcount(o) for o in watched]
    tracemalloc.start()
    try:
        for _ in range(20):
            once()
        gc.collect()
        base = tracemalloc.get_traced_memory()[0]
        for _ in range(2000):
            once()
        gc.collect()
        grown = tracemalloc.get_traced_memory()[0] - base
    finally:
        tracemalloc.stop()
    assert [sys.getrefcount(o) for o in watched] == counts
    assert grown < 64 * 1024, f"{grown} bytes more after 2000 rounds"


# -- choosing the loop ------------------------------------------------------------------------

def test_choice_of_loop(robot, monkeypatch):
    p = Plant(plant_robot(robot, "masses"))
    g = tune_gains(robot)
    monkeypatch.setenv(servo_mod.SERVO_LOOP_ENV, "python")
    assert ServoLoop(p, g, robot.tau_max).impl == "python"
    monkeypatch.setenv(servo_mod.SERVO_LOOP_ENV, "fortran")
    with pytest.raises(InputError, match="ROBOLANG_SERVO_LOOP='fortran': the servo loop must "
                                         "be one of auto, compiled, python"):
        ServoLoop(p, g, robot.tau_max)
    monkeypatch.delenv(servo_mod.SERVO_LOOP_ENV)
    want = "compiled" if servo_mod.compiled_loop_available() else "python"
    assert ServoLoop(p, g, robot.tau_max).impl == want
    assert ServoLoop(p, g, robot.tau_max, impl="python").impl == "python"
    monkeypatch.setattr(servo_mod, "_servoloop", None)         # as without a compiler
    assert ServoLoop(p, g, robot.tau_max).impl == "python"
    with pytest.raises(InputError, match="impl=compiled: robolang.control._servoloop is not "
                                         "built"):
        ServoLoop(p, g, robot.tau_max, impl="compiled")


def test_stale_build_is_not_used(compiled, robot, monkeypatch):
    p = Plant(plant_robot(robot, "masses"))
    monkeypatch.setattr(servo_mod, "SERVOLOOP_API", compiled.API_VERSION + 1)
    assert ServoLoop(p, tune_gains(robot), robot.tau_max).impl == "python"
    with pytest.raises(InputError, match="a stale build"):
        ServoLoop(p, tune_gains(robot), robot.tau_max, impl="compiled")


def test_bad_state_raises_for_both_loops(robot):
    p = Plant(plant_robot(robot, "masses"))
    loop = ServoLoop(p, tune_gains(robot), robot.tau_max, impl="python")
    q_ref, qd_ref, tau = stretch(robot, m=5)
    with pytest.raises(InputError, match=r"writable contiguous float64 array of shape \(10,\)"):
        loop.run(np.zeros(10, dtype=np.float32), q_ref, qd_ref, tau)


def test_a_signal_interrupts_a_long_stretch(compiled, robot):
    """Ctrl-C (here SIGALRM's handler raising) stops the compiled loop mid-stretch: it
    checks for signals every 1,000 samples, as the Python loop does between statements."""
    import signal

    class Alarm(Exception):
        pass

    def handler(signum, frame):
        raise Alarm
    _, cc = both(robot, "masses")
    m = 400_000                                   # ≥ 1.5 s of CPU: the alarm comes first
    q_ref, qd_ref, tau = (np.broadcast_to(robot.home(), (m, robot.n)),
                          np.zeros((m, robot.n)), np.zeros((m, robot.n)))
    x = np.concatenate([robot.home() + 0.01, np.zeros(robot.n)])
    old = signal.signal(signal.SIGALRM, handler)
    try:
        signal.setitimer(signal.ITIMER_REAL, 0.05)
        with pytest.raises(Alarm):
            cc.run(x, q_ref, qd_ref, tau)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    assert np.isfinite(x).all()
